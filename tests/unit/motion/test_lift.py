"""Lift trajectories: structure, key pose, collision-free reaching, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
from dexdata.grasp.init import InitParams, initial_poses
from dexdata.objects.items import table_mesh
from dexdata.kernels_setup import init_warp
from dexdata.motion.lift import (
    KeyPoses,
    LiftTrajectoryParams,
    _optimise_reach,
    _penetration,
    plan_lift,
    world_root_poses,
)

PARAMS = LiftTrajectoryParams(reach_iterations=60)


@pytest.fixture(scope="module")
def scene(hand_assets):
    init_warp(None)
    hand = HandGeometry.load(hand_assets("inspire"), "cpu")
    box = trimesh.creation.box((0.05, 0.05, 0.08))
    box.apply_translation((0.0, 0.0, 0.04))
    start = initial_poses(hand, box.convex_hull, 6, np.random.default_rng(0),
                          InitParams(distance_lower_m=0.01, distance_upper_m=0.02), True)
    keys = KeyPoses(start["root_pos_world"].numpy().astype(float),
                    rot6d_to_matrix(start["root_rot6d"]).numpy().astype(float), start["q"].numpy().astype(float))
    return hand, box, keys


def _frame_poses(hand, frames, base_quat):
    """(N, T) frames in their base frames -> world root positions, rotations, joints as torch
    tensors (N * T, ...)."""
    pos, rot = world_root_poses(frames, base_quat)
    return (torch.tensor(pos.reshape(-1, 3), dtype=torch.float32),
            torch.tensor(rot.reshape(-1, 3, 3), dtype=torch.float32),
            torch.tensor(frames[..., 6:].reshape(-1, frames.shape[-1] - 6), dtype=torch.float32))


def test_structure_key_pose_and_lift(scene):
    hand, box, keys = scene
    out = plan_lift(hand, keys, [box], np.zeros(6, int), table_mesh(), np.random.default_rng(1), PARAMS)
    frames = out["frames"]
    assert frames.shape == (6, PARAMS.num_frames, 6 + hand.num_dof) and frames.dtype == np.float32
    k = PARAMS.key_frame
    assert (out["key_frame"] == k).all()
    pos, rot = world_root_poses(frames, out["base_quat_wxyz_world"])
    np.testing.assert_allclose(pos[:, k], keys.root_pos_world, atol=1e-5)
    np.testing.assert_allclose(rot[:, k], keys.root_rot_world, atol=1e-5)
    np.testing.assert_allclose(frames[:, k, 3:6], 0.0, atol=1e-5)  # the base is the key rotation
    assert np.abs(frames[:, :, 4]).max() < np.radians(75)  # far from the gimbal lock at ry = 90 deg
    np.testing.assert_allclose(frames[:, k, 6:], keys.q, atol=1e-6)
    # lift: the hand ends lift + margin above the key pose, joints squeezed past the key pose
    rise = pos[:, -1, 2] - keys.root_pos_world[:, 2]
    np.testing.assert_allclose(rise, PARAMS.lift_height_m + PARAMS.lift_margin_m, atol=1e-5)
    closing = hand.closing.numpy()
    assert ((frames[:, -1, 6:] - keys.q) * closing >= -1e-6).all()
    # continuous: no frame-to-frame jump in any target
    assert np.abs(np.diff(frames[:, :, 3:6], axis=1)).max() < 0.2
    assert np.abs(np.diff(pos, axis=1)).max() < 0.05
    # the start is away from the object and above the table
    p0, r0, q0 = _frame_poses(hand, frames[:, :1], out["base_quat_wxyz_world"])
    link_pos, link_rot = hand.links(p0, r0, q0)
    centers = hand.spheres_world(link_pos, link_rot)
    assert float((centers[..., 2] - hand.sphere_radius).min()) >= PARAMS.start_min_height_m - 1e-4
    assert np.linalg.norm(pos[:, 0] - pos[:, PARAMS.reach_frames - 1], axis=1).min() > 0.1


def test_reaching_is_collision_free(scene):
    """Every reach frame, checked independently from the written frames, penetrates neither the
    object nor the table by more than a millimetre."""
    from dexdata.kernels.meshes import MeshBank

    hand, box, keys = scene
    out = plan_lift(hand, keys, [box], np.zeros(6, int), table_mesh(), np.random.default_rng(2), PARAMS)
    assert out["pregrasp_clear"].all()
    r = PARAMS.reach_frames
    pos, rot, q = _frame_poses(hand, out["frames"][:, :r], out["base_quat_wxyz_world"])
    bank = MeshBank.from_trimesh([box, table_mesh()], "cpu")
    pen = _penetration(hand, bank, np.zeros(len(q), int), pos, rot, q, torch.tensor([1], dtype=torch.int32))
    assert float(pen.max()) <= 1e-3
    np.testing.assert_allclose(out["max_reach_penetration_m"], pen.reshape(6, r).max(1).values.numpy(), atol=1e-4)


def test_reach_optimisation_moves_a_path_out_of_an_obstacle(scene):
    """A straight path through a box: the optimiser bends it out (ends fixed)."""
    from dexdata.kernels.meshes import MeshBank

    hand, _, keys = scene
    wall = trimesh.creation.box((0.04, 0.3, 0.3))
    wall.apply_translation((0.0, 0.0, 0.3))
    r = 16
    s = np.linspace(0, 1, r)
    a, b = np.array([-0.25, 0.0, 0.3]), np.array([0.25, 0.0, 0.3])
    pos = (a + s[:, None] * (b - a))[None]
    rot = np.repeat(np.eye(3)[None, None], r, axis=1)
    q = np.repeat(keys.q[:1, None], r, axis=1)
    bank = MeshBank.from_trimesh([wall], "cpu")
    scene_idx = torch.zeros(0, dtype=torch.int32)
    params = LiftTrajectoryParams(reach_iterations=0)
    *_, before = _optimise_reach(hand, bank, scene_idx, np.zeros(1, int), pos, rot, q, params)
    params = LiftTrajectoryParams(reach_iterations=300, reach_lr=0.005)
    new_pos, _, _, after = _optimise_reach(hand, bank, scene_idx, np.zeros(1, int), pos, rot, q, params)
    assert before[0] > 0.05 and after[0] < 0.2 * before[0]
    np.testing.assert_allclose(new_pos[0, [0, -1]], pos[0, [0, -1]], atol=1e-7)


def test_deterministic_and_bad_input(scene):
    hand, box, keys = scene
    a = plan_lift(hand, keys, [box], np.zeros(6, int), table_mesh(), np.random.default_rng(3), PARAMS)
    b = plan_lift(hand, keys, [box], np.zeros(6, int), table_mesh(), np.random.default_rng(3), PARAMS)
    np.testing.assert_array_equal(a["frames"], b["frames"])
    bad = KeyPoses(keys.root_pos_world.copy(), keys.root_rot_world, keys.q)
    bad.root_pos_world[2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        plan_lift(hand, bad, [box], np.zeros(6, int), table_mesh(), np.random.default_rng(3), PARAMS)
    with pytest.raises(ValueError, match="joints"):
        plan_lift(hand, KeyPoses(keys.root_pos_world, keys.root_rot_world, keys.q[:, :2]), [box],
                  np.zeros(6, int), table_mesh(), np.random.default_rng(3), PARAMS)
    with pytest.raises(ValueError, match="lift frame"):
        LiftTrajectoryParams.from_config({"num_frames": 30})
