"""The benchmark environments (:mod:`dexdata.envs.tasks`) on a small real release: real SAPIEN
physics (the filter's TrajectorySimulator), real warp ray casts, a release built by
``build_release`` from demonstrations the real filter labelled (``tests/_small_release.py``, the
session fixture ``lift_release``)."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch
from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

from _small_release import DEMOS, HAND
from dexdata.config import load_config
from dexdata.envs import ObjectCamera, env_id, make_env, register_all, registered_ids, registry_hands
from dexdata.errors import ConfigError, ReleaseError

pytestmark = pytest.mark.physics
LIFT = "DexLift-inspire-v1"


@pytest.fixture(scope="module")
def built(lift_release):
    return lift_release


@pytest.fixture(scope="module")
def env(built):
    e = gym.make(LIFT, release=str(built["release"]), split="train", num_points=256)
    yield e
    e.close()


def _train_demo(env) -> str:
    """A train-split demonstration of the train cylinder (the split's draw decides which)."""
    return [d.demo_id for d in env.unwrapped.source.demos if f"/{DEMOS[0][0]}/" in d.demo_id][0]


def replay(env, actions):
    """Step ``actions`` (N, 6 + A); the last step's (obs, terminated, truncated, info) and the
    truncation flags of every step."""
    truncs = []
    for a in actions:
        obs, _, term, trunc, info = env.step(torch.as_tensor(a, dtype=torch.float32))
        truncs.append(bool(trunc[0]))
    return obs, term, trunc, info, truncs


def demo_actions(demo, horizon: int) -> np.ndarray:
    return np.concatenate([demo.frames, np.repeat(demo.frames[-1:], horizon - len(demo.frames), axis=0)])


def test_every_registry_hand_is_registered():
    hands = sorted(load_config()["hands"]["registry"])
    assert registry_hands() == hands
    want = {env_id(t, h) for h in hands for t in ("lift", "articulation")}
    assert want == set(registered_ids())
    assert {"DexLift-inspire-v1", "DexArticulate-inspire-v1", "DexLift-shadow-v1", "DexLift-ability-v1"} <= want
    assert all(i in gym.registry for i in want)
    # a new hand is one registry entry away: registering its name gives both ids
    assert register_all(["newhand"]) == ["DexLift-newhand-v1", "DexArticulate-newhand-v1"]
    assert gym.registry["DexLift-newhand-v1"].additional_wrappers == ()


def test_filter_accepted_the_demonstrations(built):
    # the release holds what the real filter accepted: the scripted lifts of the fixture
    assert all(built["labels"]), built["labels"]


def test_replaying_a_successful_demonstration_succeeds(built, env):
    demo_id = _train_demo(env)
    obs, info = env.reset(options={"demo_id": demo_id})
    base = env.unwrapped
    demo = base.demo
    assert info["demo_id"] == demo_id and info["object_id"] == DEMOS[0][0]
    horizon = info["horizon_steps"]
    assert horizon == len(demo.frames) + 13  # the filter's hold: ceil(0.5 s x 25 Hz) frames
    assert obs["qpos"].shape == (1, 6 + base.simulator.num_actuated) and obs["qpos"].dtype == torch.float32
    assert obs["object_points_world_m"].shape == (1, 256, 3)
    assert obs["object_pose_world"].shape == (1, 7)
    np.testing.assert_allclose(obs["qpos"][0].numpy(), demo.frames[0], atol=1e-6)  # the reset is frame 0
    np.testing.assert_allclose(obs["object_pose_world"][0, :3].numpy(), demo.row["object_pos_world_m"], atol=1e-6)
    assert not bool(info["success"][0])
    obs, term, trunc, info, truncs = replay(env, demo_actions(demo, horizon))
    assert truncs == [False] * (horizon - 1) + [True]
    assert bool(info["success"][0]) and info["failure_reason"] == "ok" and not bool(term[0])
    # the filter's physics, step for step: the same rise as the filter measured
    filt = built["results"][demo_id]
    assert base.rollout.lift_height_m() == pytest.approx(filt.lift_height_m, abs=1e-9)
    assert float(info["lift_height_m"][0]) == pytest.approx(demo.row["lift_height_m"], abs=1e-6)
    assert obs["object_pose_world"][0, 2] > demo.row["object_pos_world_m"][2] + 0.35


def test_the_same_scene_with_the_hand_held_open_fails(built, env):
    demo_id = _train_demo(env)
    _, info = env.reset(options={"demo_id": demo_id})
    demo = env.unwrapped.demo
    actions = demo_actions(demo, info["horizon_steps"])
    actions[:, 6:] = demo.frames[0, 6:]  # the approach's open hand, all the way up
    _, term, trunc, info, _ = replay(env, actions)
    assert bool(trunc[0]) and not bool(info["success"][0])
    assert info["failure_reason"] in ("dropped", "never_touched", "few_fingers")
    assert float(info["lift_height_m"][0]) < 0.1


def test_the_hand_hides_the_object_points_behind_it(built, env):
    """The cloud is ray cast against the object and the hand's links at their poses: at the grasp
    the fingers hide part of the cylinder; the points left are the object-only view's points of the
    same pixels; the same state gives the same cloud."""
    env.reset(options={"demo_id": _train_demo(env)})
    base = env.unwrapped
    demo = base.demo
    obs, *_ = replay(env, demo.frames[:demo.row["key_frame"] + 1])  # approach and close: the grasp
    camera = base._camera(demo)
    parts, links = base.rollout.part_poses_world(), base.rollout.hand_link_poses_world()
    meshes = base.source.object_meshes(demo.row["object_id"])  # the lift object at its scale, as the env's
    alone = ObjectCamera({n: (np.asarray(m.vertices) * demo.row["object_scale_m"], np.asarray(m.faces))
                          for n, m in meshes.items()}, base.camera_params)
    free, _ = alone.hits(parts)
    seen, _ = camera.hits(parts, links)
    assert base.num_visible_points == len(seen) and 0 < len(seen) < 0.9 * len(free)
    assert {tuple(p) for p in seen.tolist()} <= {tuple(p) for p in free.tolist()}
    assert len(camera.segments(parts, links)["occluder"][0]) > 0
    cloud = obs["object_points_world_m"][0].numpy()
    np.testing.assert_array_equal(cloud, camera.points(parts, 256, links)[0])
    env.reset(options={"demo_id": demo.demo_id})
    again, *_ = replay(env, demo.frames[:demo.row["key_frame"] + 1])
    np.testing.assert_array_equal(again["object_points_world_m"][0].numpy(), cloud)  # deterministic


def test_hand_occlusion_off_gives_the_object_alone(built):
    e = gym.make(LIFT, release=str(built["release"]), split="test_unseen", num_points=64, hand_occlusion=False)
    try:
        e.reset(seed=0)
        base = e.unwrapped
        assert base._camera(base.demo).occluder_names == []
        obs, *_ = replay(e, base.demo.frames[:base.demo.row["key_frame"] + 1])
        parts = base.rollout.part_poses_world()
        cloud = obs["object_points_world_m"][0].numpy()
        np.testing.assert_array_equal(cloud, base._camera(base.demo).points(parts, 64)[0])
    finally:
        e.close()


def test_reset_by_seed_is_deterministic(built, env):
    ids = []
    for seed in (0, 1, 0):
        obs, info = env.reset(seed=seed)
        ids.append((info["demo_id"], obs["object_points_world_m"].clone()))
    assert ids[0][0] == ids[2][0]
    assert torch.equal(ids[0][1], ids[2][1])
    assert ids[0][0] in {d.demo_id for d in env.unwrapped.source.demos}


def test_splits_partition_the_release(built):
    seen = {}
    for split in ("train", "test_seen", "test_unseen"):
        try:
            e = gym.make(LIFT, release=str(built["release"]), split=split, test_seen_fraction=0.5)
        except ReleaseError as exc:  # a split the draw left empty says so
            assert split == "test_seen" and "no lift demonstrations" in str(exc)
            continue
        seen[split] = {d.demo_id for d in e.unwrapped.source.demos}
        e.close()
    assert seen["test_unseen"] == {d for d in built["results"] if f"/{DEMOS[2][0]}/" in d}
    assert not seen["train"] & seen["test_unseen"] and not seen["train"] & seen.get("test_seen", set())
    assert set().union(*seen.values()) == set(built["results"])


def test_bad_action_is_refused(built, env):
    env.reset(options={"demo_id": _train_demo(env)})
    with pytest.raises(ValueError, match="action of shape"):
        env.step(torch.zeros(5))


def test_unknown_task_or_hand_names_the_registry():
    with pytest.raises(ConfigError, match="hands.registry"):
        make_env("lift", "nohand", release="unused")
    with pytest.raises(ConfigError, match="task 'push'"):
        make_env("push", HAND, release="unused")


def test_release_without_the_task_or_hand(built):
    with pytest.raises(ReleaseError,
                       match=r"data/lift/shadow: the release has no lift demonstrations of hand 'shadow'"):
        gym.make("DexLift-shadow-v1", release=str(built["release"]))
    with pytest.raises(ReleaseError, match=r"data/articulation/inspire: the release has no articulation"):
        gym.make("DexArticulate-inspire-v1", release=str(built["release"]))
    with pytest.raises(ReleaseError, match="not a dexdata release"):
        gym.make(LIFT, release=str(built["release"] / "missing"))


def test_missing_work_folder(built, tmp_path):
    copy = tmp_path / "data" / "releases" / "copy" / "0.1.0"
    shutil.copytree(built["release"], copy)
    with pytest.raises(ReleaseError, match=r"manifest.json: the work folder .*data/work the release was built from "
                                           r"does not exist"):
        gym.make(LIFT, release=str(copy))


def test_missing_object_files_name_the_folder(built, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(built["work"].parent, data)
    for coacd in (data / "work" / "assets" / "objects").glob("*/coacd"):
        shutil.rmtree(coacd)
    release = data / "releases" / "env-release" / "0.1.0"
    with pytest.raises(ReleaseError, match=r"assets/objects/proc-cylinder-000[01]/coacd: object .* has no convex "
                                           r"parts in the release's work folder"):
        gym.make(LIFT, release=str(release))
    shutil.rmtree(data / "work" / "assets" / "hands")
    with pytest.raises(ReleaseError, match=r"hands/inspire/model/model.json: hand 'inspire' model not found"):
        gym.make(LIFT, release=str(release))


def test_cpu_gym_wrapper_gives_unbatched_numpy(built):
    env = CPUGymWrapper(gym.make(LIFT, release=str(built["release"]), num_points=32))
    try:
        obs, info = env.reset(seed=2)
        assert obs["qpos"].shape == (12,) and obs["object_points_world_m"].shape == (32, 3)
        obs, reward, term, trunc, info = env.step(env.unwrapped.demo.frames[0])
        assert isinstance(obs["qpos"], np.ndarray) and trunc is False and term is False and reward == 0.0
    finally:
        env.close()
