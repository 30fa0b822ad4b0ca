"""The MuJoCo C stepped episode on an articulated object: the envs' small articulation release
(tests/unit/envs/_arti_inputs.py: the scripted Inspire drawer pull the SAPIEN filter accepted)
replayed frame by frame is the MuJoCo filter's ``run_articulated`` (which labels it a success too:
checked first, the engines need not agree), its open-hand twin fails, and the batched loop
(camera on the drawer's links posed from MuJoCo, the ensembling, the verdict) opens the drawer."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from dexdata.envs.source import ReleaseSource
from dexdata.physics import ArticulatedSimObject
from dexdata.physics.episodes import episode_batch
from dexdata.physics.mujoco.episode import MujocoSteppedRollout
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.tasks import articulation_targets, articulation_verdict
from dexdata.policy.batched import hand_occluders, make_verdict, release_scenes, run_batch, scene_cameras
from dexdata.policy.nets import PolicySpec

pytestmark = pytest.mark.physics

_spec = importlib.util.spec_from_file_location("_arti_inputs", Path(__file__).parents[1] / "envs" / "_arti_inputs.py")
_arti_inputs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_arti_inputs)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    built = _arti_inputs.make_articulation_release(tmp_path_factory.mktemp("mujoco-arti-release"))
    return ReleaseSource(built["release"], "articulation", "inspire", "train", test_seen_fraction=0.0)


def _step_all(rollout, targets):
    for frame in targets:
        rollout.step(frame)
    return rollout.observation()


def test_the_drawer_pull_replays_as_the_mujoco_filter_labels_it(source):
    sim, rollout, verdict = source.physics_params()
    core = MujocoRollout(source.hand_model_dir, rollout, sim)
    demo = source.demos[0]
    obj = ArticulatedSimObject(source.articulated_dir(demo.row["object_id"]), demo.object_pose_world)
    key = int(demo.row["key_frame"])
    targets = articulation_targets(demo.frames, verdict, source.control_hz)
    filt = core.run_articulated(targets, obj, key_frame=key, base_pose_world=demo.base_pose_world)
    assert articulation_verdict(filt, verdict, core.finger_of) == (True, "ok")  # MuJoCo accepts it too
    episode = MujocoSteppedRollout(core, obj, demo.frames[0], demo.base_pose_world, key)
    assert episode.joint_value() == 0.0
    obs = _step_all(episode, targets)
    assert articulation_verdict(obs, verdict, core.finger_of) == (True, "ok")
    np.testing.assert_array_equal(obs.joint_values, filt.joint_values)
    assert obs.key_frame_joint_value == filt.key_frame_joint_value
    assert (obs.touched_links, obs.final_contact_links, obs.touched_other_links) == (
        filt.touched_links, filt.final_contact_links, filt.touched_other_links)
    assert (obs.frames_run, obs.steps_run) == (filt.frames_run, filt.steps_run)
    # the links by their URDF names (the camera's parts), the drawer slid out of its root
    poses = episode.part_poses_world()
    assert set(source.object_meshes(demo.row["object_id"])) <= set(poses)
    np.testing.assert_allclose(episode.object_pose_world()[:3], demo.object_pose_world[:3, 3], atol=1e-9)
    open_hand = targets.copy()
    open_hand[:, 6:] = targets[0, 6:]
    failed = _step_all(MujocoSteppedRollout(core, obj, open_hand[0], demo.base_pose_world, key), open_hand)
    assert not articulation_verdict(failed, verdict, core.finger_of)[0]


class Oracle:
    def __init__(self, frames: np.ndarray, horizon: int):
        self.frames, self.t = frames, 0
        self.spec = PolicySpec(kind="bc_pointnet", num_dof=frames.shape[1], horizon=horizon, num_points=64,
                               global_points=64)

    def chunk(self, points, centroid, qpos):
        self.t += 1
        return torch.from_numpy(self.frames[np.minimum(self.t - 1 + np.arange(self.spec.horizon),
                                                       len(self.frames) - 1)])[None]


def test_the_batched_loop_opens_the_drawer_on_mujoco(source):
    sim, rollout, verdict = source.physics_params()
    scene = release_scenes(source, [0])[0]
    assert scene.camera_key[1] == 1.0  # an articulated object's meshes are at their URDF scale
    batch = episode_batch("mujoco", source.hand_model_dir, rollout, sim, None, [scene.obj], [scene.first_frame],
                          [scene.base_pose_world], [scene.key_frame], [scene.horizon_steps])
    frames = source.demo(scene.demo_id).frames.astype(np.float64)
    cameras = scene_cameras([scene], source.object_meshes, occluders=hand_occluders(batch, source.hand_model_dir))
    rows = run_batch(Oracle(frames, 4), batch, cameras,
                     make_verdict("articulation", verdict, batch.finger_of), decay=0.2)
    assert rows[0]["success"] and rows[0]["failure_reason"] == "ok" and rows[0]["steps"] == scene.horizon_steps
    assert batch.rollouts[0].joint_value() > 0.05  # the drawer is out


@pytest.mark.skipif(importlib.util.find_spec("mujoco_warp") is None, reason="mujoco_warp is not installed")
def test_mjwarp_refuses_articulation_episodes_by_name(source):
    sim, rollout, _ = source.physics_params()
    scene = release_scenes(source, [0])[0]
    with pytest.raises(ValueError, match=r"episode 0: the mjwarp backend evaluates lift episodes only .* got "
                                         r"ArticulatedSimObject; evaluate articulation with --backend mujoco"):
        episode_batch("mjwarp", source.hand_model_dir, rollout, sim, None, [scene.obj], [scene.first_frame],
                      [scene.base_pose_world], [scene.key_frame], [scene.horizon_steps], device="cpu")
