"""The hand's occlusion on the MuJoCo evaluation backends (docs/benchmark.md, "Evaluation
backends"): the MuJoCo episodes' hand link frames are SAPIEN's (the frames the hand model's
collision meshes are given in), so the occluded cloud of ``--backend mujoco`` / ``mjwarp`` is the
SAPIEN environment's (the training observations') at the same state; on the environments' small
real release (the session fixture ``lift_release``), real SAPIEN and MuJoCo, real warp ray casts."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from dexdata.envs.source import ReleaseSource
from dexdata.physics import SimObject
from dexdata.physics.mujoco.episode import MujocoEpisodeBatch
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.sapien.episode import SteppedRollout
from dexdata.policy.batched import hand_occluders, release_scenes, scene_cameras

pytestmark = pytest.mark.physics

LIFT = "DexLift-inspire-v1"


@pytest.fixture(scope="module")
def source(lift_release):
    return ReleaseSource(lift_release["release"], "lift", "inspire", "train")


@pytest.fixture(scope="module")
def env(lift_release):
    e = gym.make(LIFT, release=str(lift_release["release"]), split="train", num_points=256)
    yield e
    e.close()


@pytest.fixture(scope="module")
def core(source):
    sim, rollout, _ = source.physics_params()
    return MujocoRollout(source.hand_model_dir, rollout, sim)


def _states(source):
    """(demonstration, frame index) pairs: the first frame (the open hand above the table) and the
    grasp (the key frame: the fingers around the object, hiding part of it) of the first two
    demonstrations; each is an episode's start when the hand is put at that frame."""
    return [(demo, f) for demo in source.demos[:2] for f in (0, int(demo.row["key_frame"]))]


def _sim_object(source, demo) -> SimObject:
    row = demo.row
    return SimObject.from_coacd_dir(source.coacd_dir(row["object_id"]), row["object_scale_m"],
                                    row["object_pos_world_m"], row["object_quat_wxyz_world"])


def _mujoco_batch(source, core, states):
    """A MuJoCo C episode batch whose episode i starts at ``states[i]`` (the hand at that frame)."""
    objs = [_sim_object(source, demo) for demo, _ in states]
    return MujocoEpisodeBatch(core, objs, [demo.frames[f] for demo, f in states],
                              [demo.base_pose_world for demo, _ in states], [None] * len(states),
                              [5] * len(states))


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The angle [rad] between two rotations (3, 3)."""
    return float(np.arccos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))


def test_the_mujoco_link_frames_are_sapiens_at_the_same_state(source, env, core):
    base = env.unwrapped
    states = _states(source)
    batch = _mujoco_batch(source, core, states)
    occluders = set(hand_occluders(batch, source.hand_model_dir))
    assert occluders and occluders == set(base._hand_meshes)  # the SAPIEN env's occluders
    for (demo, f), mj_links in zip(states, batch.hand_link_poses_world()):
        sapien = SteppedRollout(base.simulator, _sim_object(source, demo), demo.frames[f], demo.base_pose_world)
        sp_links = sapien.hand_link_poses_world()
        assert occluders <= set(mj_links) and occluders <= set(sp_links)
        assert set(mj_links) == set(sp_links)  # every link of the simulation URDF, floating frames too
        for name in sp_links:
            np.testing.assert_allclose(mj_links[name][:3, 3], sp_links[name][:3, 3], atol=1e-4, err_msg=name)
            assert _rotation_angle(mj_links[name][:3, :3], sp_links[name][:3, :3]) < 1e-3, name


def test_the_mujoco_backends_occluded_cloud_is_the_sapien_envs(source, env, core):
    """At the same state the MuJoCo batch's camera (the hand model's link meshes as occluders, posed
    by MuJoCo's link frames) sees the SAPIEN environment's points: at the grasp the hand hides part
    of the object in both, the same pixels within a few (measured: the same counts)."""
    base = env.unwrapped
    states = _states(source)
    batch = _mujoco_batch(source, core, states)
    # the scenes' camera keys (object, mesh scale) are the states' demonstrations'
    scenes = [dataclasses.replace(release_scenes(source, [0])[0],
                                  camera_key=(str(demo.row["object_id"]), float(demo.row["object_scale_m"])))
              for demo, _ in states]
    cameras = scene_cameras(scenes, source.object_meshes, base.camera_params,
                            occluders=hand_occluders(batch, source.hand_model_dir))
    alone = scene_cameras(scenes, source.object_meshes, base.camera_params)
    hidden = []
    for i, ((demo, f), parts, links) in enumerate(zip(states, batch.part_poses_world(), batch.hand_link_poses_world())):
        sapien = SteppedRollout(base.simulator, _sim_object(source, demo), demo.frames[f], demo.base_pose_world)
        sp_parts, sp_links = sapien.part_poses_world(), sapien.hand_link_poses_world()
        np.testing.assert_allclose(parts["object"], sp_parts["object"], atol=1e-9)  # the start pose, both
        env_cam = base._camera(demo)  # the environment's camera of this demonstration (occluders: the hand)
        assert env_cam.occluder_names
        want, _ = env_cam.hits(sp_parts, sp_links)
        got, _ = cameras[i].hits(parts, links)
        free, _ = alone[i].hits(parts)
        tol = max(3, 0.01 * len(want))
        assert abs(len(got) - len(want)) <= tol, (demo.demo_id, f, len(got), len(want))
        # the points seen are the object-only view's: fewer of the same pixels, none made up
        assert {tuple(p) for p in got.tolist()} <= {tuple(p) for p in free.tolist()}
        shared = {tuple(p) for p in got.tolist()} & {tuple(p) for p in want.tolist()}
        assert len(shared) >= len(want) - tol
        hidden.append((len(free) - len(want)) / tol)
    # at the grasp the fingers hide several times the tolerance's pixels (measured: 47 of 1,122 pixels,
    # the same 1,075 seen on both backends): the check bites
    assert max(hidden) > 3, hidden

