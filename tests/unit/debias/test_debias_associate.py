"""The associated point: heading points of real hands, the ray rule, frames, errors."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from debias_helpers import SCALE_M, grasp_rows_table, mid_joints, pose_pointing_at
from dexdata.debias.associate import (
    HandHeading, associate_grasps, associated_point_index, heading_points, quat_wxyz_to_matrix,
)
from dexdata.debias.objects import PointClouds, load_unit_points
from dexdata.errors import AssetError, DexdataError, HandDescriptionError


def _pose0(object_dir):
    p = pq.read_table(object_dir / "stable" / "stable_poses.parquet").to_pylist()[0]
    return np.asarray(p["pos_table_m"]), np.asarray(p["quat_wxyz_table"])


def _world_cloud(object_dir):
    cloud = load_unit_points(object_dir)
    pos, quat = _pose0(object_dir)
    rot = quat_wxyz_to_matrix(quat)[0]
    return cloud[:, :3] * SCALE_M @ rot.T + pos, cloud[:, 3:] @ rot.T, pos, quat


# -- heading points ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["shadow", "inspire", "ability"])
def test_fingertips_are_at_the_end_of_the_finger(heading_hand, name):
    hand = heading_hand(name)
    pts = hand.points
    if name == "shadow":
        # the distal link origin is the last joint: the tip is 2-4 cm further out
        for tip in (pts.thumb_tip_link_m, pts.middle_tip_link_m):
            assert 0.02 < np.linalg.norm(tip) < 0.045
        assert pts.middle_from == "farthest body vertex from rh_mfdistal origin"
    else:
        # the tip links are empty frames at the tip; the rule lands next to them
        for tip in (pts.thumb_tip_link_m, pts.middle_tip_link_m):
            assert np.linalg.norm(tip) < 0.01
    assert pts.palm_from == "collision surface centroid"


@pytest.mark.parametrize("name", ["shadow", "inspire", "ability", "allegro", "leap"])
def test_heading_points_of_every_registry_hand(name):
    """The tip is never nearer the finger's last joint than the tip link's origin (but for the
    millimetre by which an empty tip frame may sit outside the mesh), and the palm centre is inside
    the palm's collision bounds."""
    from dexdata.hands.model import link_collision_mesh
    from dexdata.hands.registry import HandSpec, builtin_hand_entries, load_hand

    spec = HandSpec.from_config(name, builtin_hand_entries()[name])
    model = load_hand(spec)
    pts = heading_points(spec, model)
    lo, hi = link_collision_mesh(model, spec.palm_link).bounds
    assert np.all(pts.palm_center_link_m >= lo - 1e-9) and np.all(pts.palm_center_link_m <= hi + 1e-9)
    hand = HandHeading(spec, model)
    q = torch.as_tensor(mid_joints(hand)[None])
    link_pos, link_rot = hand.kin.forward(q)
    _, thumb, middle = hand.keypoints_world(torch.zeros(1, 3, dtype=torch.float64),
                                            torch.eye(3, dtype=torch.float64)[None], q)
    by_child = {j.child: j for j in model.joints}
    for tip_link, tip in ((spec.thumb_tip, thumb[0]), (spec.middle_tip, middle[0])):
        top = tip_link
        while by_child[top].kind == "fixed":
            top = by_child[top].parent
        joint = link_pos[0, hand.kin.link_names.index(top)]
        origin = link_pos[0, hand.kin.link_names.index(tip_link)]
        assert (tip - joint).norm() >= (origin - joint).norm() - 0.001
        assert (tip - joint).norm() < 0.08


def test_heading_points_follow_the_forward_kinematics(heading_hand):
    hand = heading_hand("shadow")
    q = torch.as_tensor(mid_joints(hand)[None])
    rot = torch.as_tensor(quat_wxyz_to_matrix(np.array([[0.9, 0.1, -0.3, 0.2]])))
    pos = torch.tensor([[0.1, -0.2, 0.3]], dtype=torch.float64)
    palm, thumb, middle = hand.keypoints_world(pos, rot, q)
    link_pos, link_rot = hand.kin.forward(q, pos, rot)
    i = hand.kin.link_names.index("rh_mfdistal")
    expect = link_rot[0, i] @ torch.as_tensor(hand.points.middle_tip_link_m) + link_pos[0, i]
    assert torch.allclose(middle[0], expect)
    origin, v, length = hand.rays_world(pos, rot, q)
    assert torch.allclose(origin, palm)
    assert torch.allclose(v * length[:, None], 0.5 * (thumb + middle) - palm)


# -- the ray rule --------------------------------------------------------------------------------
def _one(points, origin=(0, 0, 0), direction=(1, 0, 0), band=0.0):
    idx, d, t = associated_point_index(torch.tensor([origin], dtype=torch.float64),
                                       torch.tensor([direction], dtype=torch.float64),
                                       torch.tensor(points, dtype=torch.float64), band)
    return int(idx[0]), float(d[0]), float(t[0])


def test_ray_rule_nearest_to_the_half_line():
    pts = [[0.1, 0.02, 0], [0.2, 0.001, 0], [0.05, 0.03, 0]]
    assert _one(pts) == (1, pytest.approx(0.001), pytest.approx(0.2))


def test_ray_rule_prefers_the_near_side_within_the_band():
    near, far = [0.05, 0.004, 0.0], [0.15, 0.0, 0.0]  # far side exactly on the ray
    assert _one([far, near], band=0.0)[0] == 0
    assert _one([far, near], band=0.005)[0] == 1
    assert _one([far, near], band=0.003)[0] == 0  # near point outside the band


def test_ray_rule_points_behind_are_measured_to_the_origin():
    # no point in front: the point nearest the palm centre
    idx, d, t = _one([[-0.05, 0.0, 0.0], [-0.01, 0.02, 0.0], [-0.2, 0.0, 0.0]])
    assert idx == 1 and d == pytest.approx(np.hypot(0.01, 0.02)) and t == pytest.approx(-0.01)
    # a point behind never beats a point in front that is as close to the half-line
    assert _one([[-0.001, 0.0, 0.0], [0.3, 0.001, 0.0]], band=0.005)[0] == 1


def test_ray_rule_exact_ties_go_to_the_lowest_index():
    pts = [[0.1, 0.0, 0.01], [0.1, 0.01, 0.0], [0.1, 0.0, -0.01]]
    assert _one(pts, band=0.0)[0] == 0
    assert _one(pts, band=0.01)[0] == 0


def test_ray_rule_batches_rays_and_points():
    pts = torch.rand(3, 50, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    o = torch.zeros(3, 3, dtype=torch.float64)
    v = torch.nn.functional.normalize(pts[:, 7], dim=-1)  # every ray passes through its point 7
    idx, d, _ = associated_point_index(o, v, pts, 0.0)
    assert idx.tolist() == [7, 7, 7] and torch.allclose(d, torch.zeros(3, dtype=torch.float64), atol=1e-12)


# -- constructed grasps on real clouds -------------------------------------------------------------
@pytest.mark.parametrize("name", ["inspire", "shadow"])
def test_a_pose_pointing_at_a_point_is_associated_with_it(debias_objects, heading_hand, name):
    hand = heading_hand(name)
    for oid, d in debias_objects.items():
        pts_w, nrm_w, obj_pos, obj_quat = _world_cloud(d)
        rng = np.random.default_rng(3)
        targets = rng.choice(np.flatnonzero(nrm_w[:, 2] > -0.5), size=8, replace=False)
        rows = []
        for k in targets:
            q = mid_joints(hand) + rng.uniform(-0.1, 0.1, hand.kin.num_actuated)
            pos, quat = pose_pointing_at(hand, pts_w[k], -nrm_w[k], q, 0.06, roll_rad=rng.uniform(-3, 3))
            rows.append({"object_id": oid, "object_pos_world_m": obj_pos, "object_quat_wxyz_world": obj_quat,
                         "root_pos_world_m": pos, "root_quat_wxyz_world": quat, "q": q})
        table = grasp_rows_table(hand, rows)
        for band in (None, 0.0):
            got = associate_grasps(table, list(debias_objects.values()), hand, near_side_band_m=band)
            assert got.column("point_index").to_pylist() == targets.tolist(), (oid, band)
            np.testing.assert_allclose(got.column("ray_distance_m").to_pylist(), 0.0, atol=1e-9)
            np.testing.assert_allclose(got.column("along_ray_m").to_pylist(), 0.06, atol=1e-9)
        # the table's columns agree with the frames: the point in the world is on the ray
        pt_obj = np.asarray(got.column("point_obj_m").to_pylist())
        rot = quat_wxyz_to_matrix(obj_quat)[0]
        np.testing.assert_allclose(pt_obj @ rot.T + obj_pos, pts_w[targets], atol=1e-12)
        c = np.asarray(got.column("palm_center_world_m").to_pylist())
        v = np.asarray(got.column("heading_world").to_pylist())
        np.testing.assert_allclose(c + 0.06 * v, pts_w[targets], atol=1e-9)


def test_association_is_invariant_to_moving_the_whole_scene(debias_objects, heading_hand):
    hand = heading_hand("inspire")
    oid, d = next(iter(debias_objects.items()))
    pts_w, nrm_w, obj_pos, obj_quat = _world_cloud(d)
    rng = np.random.default_rng(0)
    rows = []
    for k in rng.choice(len(pts_w), 6, replace=False):
        q = mid_joints(hand)
        # off-axis on purpose, so the answer is not trivially the target
        pos, quat = pose_pointing_at(hand, pts_w[k] + rng.normal(0, 0.01, 3), -nrm_w[k] + rng.normal(0, 0.3, 3),
                                     q, 0.08)
        rows.append({"object_id": oid, "object_pos_world_m": obj_pos, "object_quat_wxyz_world": obj_quat,
                     "root_pos_world_m": pos, "root_quat_wxyz_world": quat, "q": q})
    base = associate_grasps(grasp_rows_table(hand, rows), [d], hand)
    from scipy.spatial.transform import Rotation

    from dexdata.grasp.hand import matrix_to_quat_wxyz

    move = Rotation.from_rotvec([0.3, -1.2, 0.7]).as_matrix()
    shift = np.array([0.4, -0.1, 0.25])
    moved = []
    for r in rows:
        ro = move @ quat_wxyz_to_matrix(r["object_quat_wxyz_world"])[0]
        rh = move @ quat_wxyz_to_matrix(r["root_quat_wxyz_world"])[0]
        moved.append({**r, "object_pos_world_m": move @ r["object_pos_world_m"] + shift,
                      "object_quat_wxyz_world": matrix_to_quat_wxyz(ro[None])[0],
                      "root_pos_world_m": move @ r["root_pos_world_m"] + shift,
                      "root_quat_wxyz_world": matrix_to_quat_wxyz(rh[None])[0]})
    other = associate_grasps(grasp_rows_table(hand, moved), [d], hand)
    assert other.column("point_index").to_pylist() == base.column("point_index").to_pylist()
    np.testing.assert_allclose(other.column("ray_distance_m").to_pylist(), base.column("ray_distance_m").to_pylist(),
                               atol=1e-9)


def test_joint_names_metadata_reorders_the_joints(debias_objects, heading_hand):
    hand = heading_hand("inspire")
    oid, d = next(iter(debias_objects.items()))
    pts_w, nrm_w, obj_pos, obj_quat = _world_cloud(d)
    q = mid_joints(hand) + np.linspace(-0.2, 0.2, hand.kin.num_actuated)
    pos, quat = pose_pointing_at(hand, pts_w[5], -nrm_w[5] + [0.2, 0.1, 0.0], q, 0.07)
    row = {"object_id": oid, "object_pos_world_m": obj_pos, "object_quat_wxyz_world": obj_quat,
           "root_pos_world_m": pos, "root_quat_wxyz_world": quat, "q": q}
    a = associate_grasps(grasp_rows_table(hand, [row]), [d], hand)
    b = associate_grasps(grasp_rows_table(hand, [row], joint_names=hand.joint_names[::-1]), [d], hand)
    assert a.column("point_index").to_pylist() == b.column("point_index").to_pylist()
    np.testing.assert_allclose(a.column("heading_world").to_pylist(), b.column("heading_world").to_pylist())


# -- errors --------------------------------------------------------------------------------------
@pytest.fixture
def one_row(debias_objects, heading_hand):
    hand = heading_hand("inspire")
    oid, d = next(iter(debias_objects.items()))
    pts_w, nrm_w, obj_pos, obj_quat = _world_cloud(d)
    q = mid_joints(hand)
    pos, quat = pose_pointing_at(hand, pts_w[0], -nrm_w[0], q, 0.05)
    return hand, d, {"object_id": oid, "object_pos_world_m": obj_pos, "object_quat_wxyz_world": obj_quat,
                     "root_pos_world_m": pos, "root_quat_wxyz_world": quat, "q": q}


def test_nan_pose_is_an_error_naming_row_and_column(one_row):
    hand, d, row = one_row
    bad = {**row, "root_pos_world_m": [0.0, np.nan, 0.1]}
    with pytest.raises(DexdataError, match=r"row 1: column 'root_pos_world_m'"):
        associate_grasps(grasp_rows_table(hand, [row, bad]), [d], hand)
    bad = {**row, "object_quat_wxyz_world": [0.0, 0.0, 0.0, 0.0]}
    with pytest.raises(DexdataError, match="zero quaternion"):
        associate_grasps(grasp_rows_table(hand, [bad]), [d], hand)


def test_unknown_object_is_an_error_naming_it(one_row):
    hand, d, row = one_row
    with pytest.raises(DexdataError, match="row 0: object 'no-such-object' is not among"):
        associate_grasps(grasp_rows_table(hand, [{**row, "object_id": "no-such-object"}]), [d], hand)


def test_rows_of_another_hand_are_an_error(one_row):
    hand, d, row = one_row
    with pytest.raises(DexdataError, match="hand"):
        associate_grasps(grasp_rows_table(hand, [{**row, "hand": "shadow"}]), [d], hand)


def test_missing_point_cloud_is_an_asset_error_naming_the_file(one_row, tmp_path):
    hand, d, row = one_row
    empty = tmp_path / row["object_id"]
    (empty / "points").mkdir(parents=True)
    with pytest.raises(AssetError, match=r"points\.npy.*point cloud not found") as e:
        associate_grasps(grasp_rows_table(hand, [row]), [empty], hand)
    assert e.value.path.endswith("points.npy")
    np.save(empty / "points" / "points.npy", np.zeros((10, 3), np.float32))
    with pytest.raises(AssetError, match=r"shape \(10, 3\)"):
        PointClouds([empty]).unit(row["object_id"])


def test_hand_without_the_named_links_is_a_hand_description_error():
    from dataclasses import replace

    from dexdata.hands.registry import HandSpec, builtin_hand_entries, load_hand

    spec = HandSpec.from_config("inspire", builtin_hand_entries()["inspire"])
    model = load_hand(spec)
    with pytest.raises(HandDescriptionError, match="middle_tip link 'no_such_link'"):
        heading_points(replace(spec, middle_tip="no_such_link"), model)
    with pytest.raises(HandDescriptionError, match="palm_link"):
        HandHeading(replace(spec, palm_link="nope"), model)


def test_hand_heading_loads_a_built_hand_folder(tmp_path):
    from dexdata.config import REPO_ROOT
    from dexdata.hands import stage as hand_stage
    from dexdata.hands.registry import builtin_hand_entries

    hand_stage.build_hand_model("ability", builtin_hand_entries()["ability"], REPO_ROOT, tmp_path / "model")
    hand = HandHeading.load(tmp_path)
    assert hand.name == "ability" and len(hand.joint_names) == 6
    with pytest.raises(AssetError, match="hand model not found"):
        HandHeading.load(tmp_path / "nowhere")


def test_empty_table_gives_an_empty_result(debias_objects, heading_hand):
    hand = heading_hand("inspire")
    table = grasp_rows_table(hand, [])
    out = associate_grasps(table, list(debias_objects.values()), hand)
    assert out.num_rows == 0 and isinstance(out, pa.Table)
