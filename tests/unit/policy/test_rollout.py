"""The benchmark's steps on a small real release in the real environments (dexdata.envs, CPU
PhysX): observations, training, closed-loop evaluation, results; an oracle policy that predicts
the demonstration's own frames replays it through the ensembling and succeeds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from dexdata.envs import env_id
from dexdata.errors import ReleaseError
from dexdata.policy import stage, stage_envs
from dexdata.policy.nets import PolicySpec
from dexdata.policy.report import read_results
from dexdata.policy.rollout import run_episode, split_size

pytestmark = pytest.mark.physics

NETWORK = {"horizon": 6, "num_points": 32, "global_points": 32, "pointnet_layers": [3, 8, 16, 32, 16],
           "hidden_layers": [16, 16], "latent_dim": 4}
TRAIN = {"steps": 2, "batch_size": 8, "log_every": 0}


@pytest.fixture(scope="module")
def built(lift_release):
    """The environments' small real release (tests/_small_release.py: the SAPIEN filter's labels)."""
    return lift_release


@pytest.fixture(scope="module")
def observations(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("obs") / "observations.parquet"
    summary = stage_envs.write_observations(built["release"], "lift", "inspire", NETWORK["num_points"], 0, out)
    assert summary["demos"] == summary["replayed_successfully"] == split_size(str(built["release"]), "lift",
                                                                               "inspire", "train", 0)
    return out


class OraclePolicy:
    """Predicts the demonstration's next H frames (the last one held): every chunk agrees on
    each step, so the ensembled action is the frame itself, whatever the weights."""

    def __init__(self, frames: np.ndarray, horizon: int):
        self.frames, self.t = frames, 0
        self.spec = PolicySpec(kind="bc_pointnet", num_dof=frames.shape[1], horizon=horizon, num_points=32,
                               global_points=32)

    def chunk(self, points, centroid, qpos):
        idx = np.minimum(self.t + np.arange(self.spec.horizon), len(self.frames) - 1)
        self.t += 1
        return torch.from_numpy(self.frames[idx])[None]


def test_the_oracle_replays_a_demonstration_through_the_ensembling(built):
    env = gym.make(env_id("lift", "inspire"), release=str(built["release"]), split="test_unseen", num_points=32)
    try:
        demo = env.unwrapped.source.demos[0]
        seed = 0  # test_unseen holds one demonstration: every seed picks it
        result = run_episode(env, OraclePolicy(demo.frames, horizon=5), seed, decay=0.3)
        assert result["demo_id"] == demo.demo_id and result["success"] and result["failure_reason"] == "ok"
        assert result["steps"] == len(demo.frames) + 13  # the frames, then the filter's hold
        open_hand = demo.frames.copy()
        open_hand[:, 6:] = demo.frames[0, 6:]
        failed = run_episode(env, OraclePolicy(open_hand, horizon=5), seed, decay=0.3)
        assert not failed["success"] and failed["failure_reason"] in ("dropped", "never_touched", "few_fingers")
    finally:
        env.close()


def test_train_evaluate_report_on_a_real_release(built, observations, tmp_path):
    release = built["release"]
    table = pq.read_table(observations)
    assert {"qpos", "object_points_world_m", "action", "success"} <= set(table.column_names)
    episodes = []
    for policy in ("bc_pointnet", "dexsimple"):
        run = tmp_path / policy
        info = stage.train(observations, release, "lift", "inspire", policy, 1.0, NETWORK, TRAIN, 0, 1,
                           run / "policy.pt", run / "curves.csv", run / "curves.png")
        assert info["demos"] >= 1 and np.isfinite(info["final_loss"])
        counts = stage_envs.evaluate(run / "policy.pt", release, "lift", "inspire", ["train", "test_unseen"], 2, 0, 0,
                                0.01, 1, run / "episodes.parquet")
        assert set(counts) == {"train", "test_unseen"}
        eps = pq.read_table(run / "episodes.parquet").to_pylist()
        assert [(e["split"], e["episode"]) for e in eps] == [("train", 0), ("train", 1), ("test_unseen", 0),
                                                           ("test_unseen", 1)]
        assert all(e["steps"] == 64 + 13 for e in eps)  # a policy's episode runs to the env's truncation
        episodes.append(run / "episodes.parquet")
    rows = stage.write_results(episodes, tmp_path / "results.parquet", tmp_path / "results.md", tmp_path / "s.png")
    assert len(rows) == 4 and all(r["episodes"] == 2 for r in rows)
    assert {r["release_sha256"] for r in read_results(tmp_path / "results.parquet")} == {
        stage.release_digest(release)}
    # a checkpoint of another hand, or of this hand on another release, is refused by name
    with pytest.raises(ValueError, match="a policy of hand 'inspire' cannot drive hand 'shadow'"):
        stage_envs.evaluate(tmp_path / "dexsimple" / "policy.pt", release, "lift", "shadow", ["train"], 1, 0, 0, 0.01, 1,
                       tmp_path / "x.parquet")


def test_a_release_without_the_task_or_hand_stops_with_what_it_holds(built, tmp_path):
    with pytest.raises(ReleaseError, match=r"no articulation demonstrations of hand 'inspire' in this release "
                                           r"\(it holds: lift/inspire \(3\)\)"):
        stage_envs.write_observations(built["release"], "articulation", "inspire", 32, 0, tmp_path / "o.parquet")
    with pytest.raises(ReleaseError, match="no lift demonstrations of hand 'shadow'"):
        stage_envs.write_observations(built["release"], "lift", "shadow", 32, 0, tmp_path / "o.parquet")
    assert not (tmp_path / "o.parquet").exists()
