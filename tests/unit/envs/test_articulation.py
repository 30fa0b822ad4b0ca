"""DexArticulate-inspire-v1 on a small real articulation release (``_arti_inputs.py``): the
filter-accepted drawer pull replayed in the environment opens the drawer as the filter saw it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from _arti_inputs import make_articulation_release
import dexdata.envs  # noqa: F401 - registers the environments

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return make_articulation_release(tmp_path_factory.mktemp("arti-release"))


def test_replaying_the_drawer_pull_opens_the_drawer(built):
    hook, open_hand = built["results"]
    assert hook.success and not open_hand.success  # the filter's labels: only the hook is released
    env = gym.make("DexArticulate-inspire-v1", release=str(built["release"]), split="train", num_points=128,
                   test_seen_fraction=0.0)
    try:
        assert [d.demo_id for d in env.unwrapped.source.demos] == [built["demo_id"]]
        obs, info = env.reset(options={"demo_id": built["demo_id"]})
        assert obs["part_qpos"].shape == (1, 1) and float(obs["part_qpos"][0, 0]) == 0.0
        assert obs["object_points_world_m"].shape == (1, 128, 3) and env.unwrapped.num_visible_points > 128
        demo = env.unwrapped.demo
        horizon = info["horizon_steps"]
        assert horizon == len(demo.frames) + 8  # ceil(0.3 s x 25 Hz)
        actions = np.concatenate([demo.frames, np.repeat(demo.frames[-1:], horizon - len(demo.frames), axis=0)])
        start = obs["object_points_world_m"][0].numpy()
        for a in actions:
            obs, _, term, trunc, info = env.step(torch.as_tensor(a))
        assert bool(trunc[0]) and not bool(term[0])
        assert bool(info["success"][0]) and info["failure_reason"] == "ok"
        assert float(info["part_opening"][0]) == pytest.approx(hook.opening, abs=1e-6)
        assert float(obs["part_qpos"][0, 0]) == pytest.approx(hook.final_joint_value, abs=1e-6)
        # the drawer slid out (object +x, turned to world +y): its links, and so the cloud, moved
        moved = np.abs(obs["object_points_world_m"][0].numpy().mean(0) - start.mean(0)).max()
        assert moved > 0.01
    finally:
        env.close()
