"""Opening trajectories follow the part: about the hinge line, or along the slide."""

from __future__ import annotations

import numpy as np
import pytest

from dexdata.objects.articulated import write_articulated
from dexdata.grasp.articulation import handle_starts, load_articulated_scene
from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
from dexdata.kernels_setup import init_warp
from dexdata.motion.articulation import OpeningParams, opening_amount, plan_articulation
from dexdata.motion.lift import KeyPoses, LiftTrajectoryParams, world_root_poses

PARAMS = LiftTrajectoryParams(reach_iterations=20)


def _keys(hand, scene, n=4):
    inter = scene.interactable
    s = handle_starts(hand, np.asarray(inter["handle_pos_obj_m"]), np.asarray(inter["handle_pull_dir_obj"]), n,
                      np.random.default_rng(1), (0.04, 0.05), 0.3, 0.1, 0.05, 4)
    return KeyPoses(s["root_pos_world"].numpy().astype(float), rot6d_to_matrix(s["root_rot6d"]).numpy().astype(float),
                    s["q"].numpy().astype(float))


@pytest.mark.parametrize("family", ["door_cabinet", "drawer"])
def test_the_hand_moves_with_the_part(hand_assets, tmp_path, family):
    init_warp(None)
    hand = HandGeometry.load(hand_assets("inspire"), "cpu")
    write_articulated(family, 2, tmp_path / family)
    scene = load_articulated_scene(tmp_path / family)
    inter = scene.interactable
    keys = _keys(hand, scene)
    out = plan_articulation(hand, keys, scene, np.random.default_rng(0), PARAMS, OpeningParams())
    k, last = PARAMS.key_frame, PARAMS.num_frames - 1
    pos, rot = world_root_poses(out["frames"], out["base_quat_wxyz_world"])
    np.testing.assert_allclose(pos[:, k], keys.root_pos_world, atol=1e-5)
    axis = np.asarray(inter["axis_obj"], float) * inter["opening_sign"]
    axis /= np.linalg.norm(axis)
    amount = opening_amount(inter, OpeningParams())
    end_rot, key_rot = rot[:, last], rot[:, k]
    if inter["type"] == "revolute":
        assert amount == pytest.approx(0.6)
        origin = np.asarray(inter["origin_obj_m"], float)

        def off_axis(p):
            d = p - origin
            return d - np.outer(d @ axis, axis)

        for t in range(k, last + 1):  # the root keeps its distance to the hinge line
            np.testing.assert_allclose(np.linalg.norm(off_axis(pos[:, t]), axis=1),
                                       np.linalg.norm(off_axis(keys.root_pos_world), axis=1), atol=1e-5)
        from scipy.spatial.transform import Rotation

        turn = Rotation.from_rotvec(axis * amount).as_matrix()  # world rotation from key to end
        np.testing.assert_allclose(end_rot, np.einsum("ij,njk->nik", turn, key_rot), atol=1e-4)
    else:
        np.testing.assert_allclose(pos[:, last] - pos[:, k], np.outer(np.ones(4), axis) * amount, atol=1e-5)
        np.testing.assert_allclose(end_rot, key_rot, atol=1e-5)
    assert np.abs(np.diff(pos[:, k:], axis=1)).max() < 0.03  # smooth opening, no jumps
    assert np.abs(np.diff(out["frames"][:, :, 3:6], axis=1)).max() < 0.2  # root angles never jump


def test_opening_is_limited_by_the_travel():
    inter = {"type": "prismatic", "opening_sign": 1, "closed": 0.0, "lower": 0.0, "upper": 0.05}
    assert opening_amount(inter, OpeningParams(open_m=0.1, open_margin_m=0.02)) == pytest.approx(0.05)
    inter = {"type": "revolute", "opening_sign": -1, "closed": 0.0, "lower": -1.5, "upper": 0.0}
    assert opening_amount(inter, OpeningParams()) == pytest.approx(0.6)
