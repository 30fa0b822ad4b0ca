"""Closed-loop evaluation on the MuJoCo engines (``--backend mujoco`` / ``mjwarp``) on the
environments' small real release (tests/_small_release.py, the session fixture ``lift_release``:
scripted Inspire lifts that the SAPIEN filter accepted): the MuJoCo C stepped episode is the MuJoCo filter's rollout step for step,
a replayed demonstration succeeds and its open-hand twin fails, the batched loop through the
camera and the ensembling, MuJoCo Warp's worlds against the MuJoCo C episodes, bad backends.

MuJoCo's and SAPIEN's labels agree on ~91% of lifts (docs/simulate.md, "Label agreement study"),
so a SAPIEN-accepted demonstration is not a MuJoCo success by itself: the tests first check that
the MuJoCo filter (``MujocoRollout.run``, the mujoco backend's lift rollout) labels the
demonstration successful too, then replay it in the episode.
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from dexdata.envs import env_id
from dexdata.envs.source import ReleaseSource
from dexdata.errors import ConfigError
from dexdata.physics import SimObject
from dexdata.physics import episodes as physics_episodes
from dexdata.physics.episodes import check_eval_backend, episode_batch
from dexdata.physics.mujoco.episode import MujocoSteppedRollout
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.tasks import lift_targets, lift_verdict
from dexdata.policy import stage, stage_envs
from dexdata.policy.batched import (centred, demo_for_seed, hand_occluders, make_verdict, release_scenes, run_batch,
                                    scene_cameras)
from dexdata.policy.data import centre_cloud
from dexdata.policy.nets import PolicySpec
from dexdata.policy.report import RUN_META
from dexdata.policy.rollout import episode_seed, evaluate_split

pytestmark = pytest.mark.physics

HAS_MJWARP = importlib.util.find_spec("mujoco_warp") is not None


@pytest.fixture(scope="module")
def built(lift_release):
    return lift_release


@pytest.fixture(scope="module")
def source(built):
    return ReleaseSource(built["release"], "lift", "inspire", "train")


@pytest.fixture(scope="module")
def core(source):
    sim, rollout, _ = source.physics_params()
    return MujocoRollout(source.hand_model_dir, rollout, sim)


def _sim_object(source, demo) -> SimObject:
    row = demo.row
    return SimObject.from_coacd_dir(source.coacd_dir(row["object_id"]), row["object_scale_m"],
                                    row["object_pos_world_m"], row["object_quat_wxyz_world"])


def _step_all(rollout, targets):
    for frame in targets:
        rollout.step(frame)
    return rollout.observation()


def test_the_episode_replays_a_demonstration_as_the_mujoco_filter_labels_it(source, core):
    _, _, verdict = source.physics_params()
    demo = source.demos[0]
    obj, key = _sim_object(source, demo), int(demo.row["key_frame"])
    targets = lift_targets(demo.frames, verdict, source.control_hz)  # the frames, then the filter's hold
    # the demonstration the SAPIEN filter accepted is a MuJoCo filter success too (the engines agree here)
    filt = core.run(targets, obj, key_frame=key, base_pose_world=demo.base_pose_world)
    assert lift_verdict(filt, verdict, core.finger_of) == (True, "ok")
    episode = MujocoSteppedRollout(core, obj, demo.frames[0], demo.base_pose_world, key)
    assert episode.lift_height_m() == 0.0 and not episode.failed
    obs = _step_all(episode, targets)
    assert lift_verdict(obs, verdict, core.finger_of) == (True, "ok")
    # step for step the filter's rollout: the same state, contacts and counters
    np.testing.assert_array_equal(obs.final_com_world_m, filt.final_com_world_m)
    np.testing.assert_array_equal(obs.key_frame_com_world_m, filt.key_frame_com_world_m)
    assert (obs.touched_links, obs.final_contact_links) == (filt.touched_links, filt.final_contact_links)
    assert (obs.frames_run, obs.steps_run) == (filt.frames_run, filt.steps_run) == (len(targets), 4 * len(targets))
    assert episode.lift_height_m() > verdict.lift_height_m - verdict.lift_tolerance_m
    assert episode.hand_qpos().shape == (6 + core.num_actuated,)
    np.testing.assert_allclose(episode.hand_qpos()[:3], targets[-1, :3], atol=2e-3)  # the root reached its target
    pose = episode.part_poses_world()["object"]
    np.testing.assert_allclose(pose[:3, 3], episode.object_pose_world()[:3])
    # the open hand: the same root motion, the fingers never close
    open_hand = targets.copy()
    open_hand[:, 6:] = targets[0, 6:]
    failed = _step_all(MujocoSteppedRollout(core, obj, open_hand[0], demo.base_pose_world, key), open_hand)
    ok, reason = lift_verdict(failed, verdict, core.finger_of)
    assert not ok and reason in ("dropped", "never_touched", "few_fingers")


def test_rollouts_of_one_object_stepped_in_turn_keep_their_own_base_pose(source, core):
    # two episodes of the same cylinder share the compiled model; each writes its base pose before it steps
    _, _, verdict = source.physics_params()
    demo = source.demos[0]
    obj = _sim_object(source, demo)
    targets = lift_targets(demo.frames, verdict, source.control_hz)[:36]  # approach and close
    alone = _step_all(MujocoSteppedRollout(core, obj, targets[0], demo.base_pose_world), targets)
    assert alone.touched_links
    away = np.asarray(demo.base_pose_world, np.float64).copy()
    away[:3, 3] += [0.5, 0.0, 0.0]  # another base frame: the hand 0.5 m from the object
    a = MujocoSteppedRollout(core, obj, targets[0], demo.base_pose_world)
    b = MujocoSteppedRollout(core, obj, targets[0], away)
    for frame in targets:
        a.step(frame)
        b.step(frame)
    np.testing.assert_array_equal(a.observation().final_com_world_m, alone.final_com_world_m)
    assert a.observation().touched_links == alone.touched_links and b.observation().touched_links == []


class BatchOracle:
    """Predicts each episode's demonstration frames (the last one held): every chunk agrees on each
    step, so the ensembled action is the frame itself."""

    def __init__(self, frames: list[np.ndarray], horizon: int, num_points: int = 32):
        self.frames, self.t = frames, 0
        self.spec = PolicySpec(kind="bc_pointnet", num_dof=frames[0].shape[1], horizon=horizon, num_points=num_points,
                               global_points=num_points)
        self.seen_points = []

    def chunk(self, points, centroid, qpos):
        assert points.shape == (len(self.frames), self.spec.num_points, 3) and qpos.shape[0] == len(self.frames)
        self.seen_points.append(centroid.numpy().copy())
        out = [f[np.minimum(self.t + np.arange(self.spec.horizon), len(f) - 1)] for f in self.frames]
        self.t += 1
        return torch.from_numpy(np.stack(out))


def test_the_batched_loop_replays_through_camera_and_ensembling_on_mujoco(built, source):
    sim, rollout, verdict = source.physics_params()
    seeds = [episode_seed(0, "lift", "inspire", "train", i) for i in range(3)]
    scenes = release_scenes(source, seeds)
    # the env's pick of each seed, the env's horizon
    for s, sc in zip(seeds, scenes):
        assert sc.demo_id == demo_for_seed(source.demos, s).demo_id
        assert sc.horizon_steps == len(source.demo(sc.demo_id).frames) + 13
    frames = [source.demo(sc.demo_id).frames.astype(np.float64) for sc in scenes]
    open_hand = frames[-1].copy()
    open_hand[:, 6:] = frames[-1][0, 6:]
    frames[-1] = open_hand  # the last episode: the open hand
    batch = episode_batch("mujoco", source.hand_model_dir, rollout, sim, None, [sc.obj for sc in scenes],
                          [f[0] for f in frames], [sc.base_pose_world for sc in scenes],
                          [sc.key_frame for sc in scenes], [sc.horizon_steps for sc in scenes])
    # the hand's links hide the object (the SAPIEN env's cloud): posed by the batch's link frames every step
    cameras = scene_cameras(scenes, source.object_meshes, occluders=hand_occluders(batch, source.hand_model_dir))
    assert all(c.occluder_names for c in cameras)
    oracle = BatchOracle(frames, horizon=5)
    timings = {}
    rows = run_batch(oracle, batch, cameras, make_verdict("lift", verdict, batch.finger_of), decay=0.3,
                     timings=timings)
    assert set(timings) == {"physics", "camera", "policy"} and all(v > 0 for v in timings.values())
    assert [r["success"] for r in rows] == [True, True, False], rows
    assert rows[-1]["failure_reason"] in ("dropped", "never_touched", "few_fingers")
    assert [r["steps"] for r in rows] == [sc.horizon_steps for sc in scenes]
    assert all(r["wall_s"] > 0 for r in rows)
    # the cloud the policy saw is where the object is: on the table first, lifted at the end (successes)
    first, last = oracle.seen_points[0], oracle.seen_points[-1]
    obj_z = [float(sc.obj.pose_world[2, 3]) for sc in scenes]
    assert np.all(np.abs(first[:, 2] - obj_z) < 0.06)
    assert last[0, 2] - first[0, 2] > 0.3 and last[2, 2] - first[2, 2] < 0.05


def test_the_batch_centring_is_the_training_sets():
    pts = np.random.default_rng(0).normal(size=(3, 7, 3)).astype(np.float32)
    for a, b in zip(centred(pts), centre_cloud(pts)):
        np.testing.assert_array_equal(a, b)


def test_evaluate_on_the_mujoco_backend_writes_the_episodes(built, tmp_path):
    release = built["release"]
    network = {"horizon": 6, "num_points": 32, "global_points": 32, "pointnet_layers": [3, 8, 16, 32, 16],
               "hidden_layers": [16, 16], "latent_dim": 4}
    obs = tmp_path / "observations.parquet"
    stage_envs.write_observations(release, "lift", "inspire", 32, 0, obs)
    stage.train(obs, release, "lift", "inspire", "bc_pointnet", 1.0, network, {"steps": 2, "batch_size": 8,
                "log_every": 0}, 0, 1, tmp_path / "policy.pt", tmp_path / "c.csv", tmp_path / "c.png")
    counts = stage_envs.evaluate(tmp_path / "policy.pt", release, "lift", "inspire", ["test_unseen"], 2, 0, 0, 0.01, 1,
                            tmp_path / "episodes.parquet", backend="mujoco")
    assert set(counts) == {"test_unseen"}
    table = pq.read_table(tmp_path / "episodes.parquet")
    eps = table.to_pylist()
    assert [(e["split"], e["episode"]) for e in eps] == [("test_unseen", 0), ("test_unseen", 1)]
    # a policy's episode runs to its horizon unless the engine failed it
    assert all(e["steps"] == 64 + 13 or e["failure_reason"] in ("unstable", "penetration_at_start") for e in eps)
    assert json.loads(table.schema.metadata[RUN_META])["backend"] == "mujoco"


def test_an_unknown_backend_or_a_missing_engine_is_a_clear_error(built, monkeypatch, tmp_path):
    with pytest.raises(ValueError,
                       match=r"unknown benchmark evaluation backend 'bullet'; known: sapien, mujoco, mjwarp"):
        check_eval_backend("bullet")
    with pytest.raises(ValueError, match="unknown benchmark evaluation backend 'bullet'"):
        evaluate_split(None, str(built["release"]), "lift", "inspire", "train", 1, 0, 0, 0.01, backend="bullet")
    real = importlib.util.find_spec
    monkeypatch.setattr(physics_episodes.importlib.util, "find_spec",
                        lambda name, *a: None if name == "mujoco_warp" else real(name, *a))
    with pytest.raises(ImportError, match=r"backend 'mjwarp' needs the 'mujoco_warp' package, which is not installed "
                                          r"\(pip install mujoco-warp"):
        check_eval_backend("mjwarp")
    with pytest.raises(ImportError, match="'mujoco_warp' package"):
        stage_envs.evaluate(tmp_path / "none.pt", built["release"], "lift", "inspire", ["train"], 1, 0, 0, 0.01, 1,
                       tmp_path / "e.parquet", backend="mjwarp")
    with pytest.raises(ConfigError):  # both are ConfigErrors: the CLI prints one line, no traceback
        check_eval_backend("mjwarp")
    with pytest.raises(ConfigError):
        check_eval_backend("bullet")
    assert check_eval_backend("mujoco") == "mujoco" and check_eval_backend("sapien") == "sapien"
    with pytest.raises(ValueError, match="its episodes are the dexdata.envs environments"):
        episode_batch("sapien", "x", None, None, None, [], [], [], [], [])
    assert env_id("lift", "inspire") == "DexLift-inspire-v1"  # the sapien backend stays the envs'


@pytest.mark.skipif(not HAS_MJWARP, reason="mujoco_warp is not installed")
def test_mjwarp_worlds_match_the_mujoco_episodes_for_a_few_steps(source):
    # 2 worlds (the two train demonstrations) x 2 control frames (256 MuJoCo steps) on warp's CPU device;
    # batch 8: the batched fields' leading dimension of the mjwarp tests, so their compiled kernels are reused
    sim, rollout, _ = source.physics_params()
    scenes = release_scenes(source, [0, 1, 2, 3])
    scenes = [scenes[0]] + [sc for sc in scenes if sc.demo_id != scenes[0].demo_id][:1]
    args = ([sc.obj for sc in scenes], [sc.first_frame for sc in scenes], [sc.base_pose_world for sc in scenes],
            [sc.key_frame for sc in scenes], [sc.horizon_steps for sc in scenes])
    cpu = episode_batch("mujoco", source.hand_model_dir, rollout, sim, None, *args)
    gpu = episode_batch("mjwarp", source.hand_model_dir, rollout, sim, None, *args, device="cpu", batch=8)
    np.testing.assert_allclose(gpu.object_heights_m(), cpu.object_heights_m(), atol=1e-6)
    np.testing.assert_allclose(gpu.hand_qpos(), cpu.hand_qpos(), atol=1e-5)
    for f in range(2):
        actions = np.stack([source.demo(sc.demo_id).frames[f] for sc in scenes])
        cpu.step(actions)
        gpu.step(actions)
        np.testing.assert_allclose(gpu.object_heights_m(), cpu.object_heights_m(), atol=1e-4)
        np.testing.assert_allclose(gpu.hand_qpos(), cpu.hand_qpos(), atol=2e-3)
        for pg, pc in zip(gpu.part_poses_world(), cpu.part_poses_world()):
            np.testing.assert_allclose(pg["object"], pc["object"], atol=1e-4)
        # the hand's link frames (the camera's occluder poses), every link of the simulation URDF
        for lg, lc in zip(gpu.hand_link_poses_world(), cpu.hand_link_poses_world()):
            assert list(lg) == list(lc) == list(cpu.sim.hand.links)
            for name in lc:
                np.testing.assert_allclose(lg[name][:3, 3], lc[name][:3, 3], atol=5e-4, err_msg=name)
                np.testing.assert_allclose(lg[name][:3, :3], lc[name][:3, :3], atol=2e-3, err_msg=name)
    assert list(gpu.frames()) == list(cpu.frames()) == [2, 2]
    assert not gpu.done().any() and not cpu.done().any()
    with pytest.raises(ValueError, match=r"actions of shape \(1, 12\), expected \(2, 12\)"):
        gpu.step(np.zeros((1, 12)))


@pytest.mark.slow
@pytest.mark.skipif(not HAS_MJWARP, reason="mujoco_warp is not installed")
def test_mjwarp_closed_loop_labels_match_the_mujoco_episodes(source):
    # the oracle's whole episodes (a demonstration and its open-hand twin) as 2 worlds, against MuJoCo C
    # (~2 s a control frame on warp's CPU device: 77 frames)
    sim, rollout, verdict = source.physics_params()
    sc = release_scenes(source, [0])[0]
    frames = source.demo(sc.demo_id).frames.astype(np.float64)
    open_hand = frames.copy()
    open_hand[:, 6:] = frames[0, 6:]
    scenes = [sc, sc]
    args = ([s.obj for s in scenes], [frames[0], open_hand[0]], [s.base_pose_world for s in scenes],
            [s.key_frame for s in scenes], [s.horizon_steps for s in scenes])
    rows = {}
    for backend, opts in (("mujoco", {}), ("mjwarp", {"device": "cpu", "batch": 8})):
        batch = episode_batch(backend, source.hand_model_dir, rollout, sim, None, *args, **opts)
        cameras = scene_cameras(scenes, source.object_meshes, occluders=hand_occluders(batch, source.hand_model_dir))
        rows[backend] = run_batch(BatchOracle([frames, open_hand], horizon=5), batch, cameras,
                                  make_verdict("lift", verdict, batch.finger_of), decay=0.3)
        rows[backend + "_heights"] = batch.object_heights_m()
    assert [r["success"] for r in rows["mjwarp"]] == [r["success"] for r in rows["mujoco"]] == [True, False]
    assert [r["steps"] for r in rows["mjwarp"]] == [r["steps"] for r in rows["mujoco"]] == [sc.horizon_steps] * 2
    np.testing.assert_allclose(rows["mjwarp_heights"], rows["mujoco_heights"], atol=2e-3)
