"""The one-call API: successes -> debiased proposal conditions (real hand, real assets)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from debias_helpers import SCALE_M, grasp_rows_table, mid_joints, pose_pointing_at
from dexdata.debias import schema
from dexdata.debias.associate import quat_wxyz_to_matrix
from dexdata.debias.conditions import (
    DebiasParams, conditions_from_counts, debias_conditions, read_grasp_tables, select_successes,
)
from dexdata.debias.frequency import point_counts_table
from dexdata.debias.objects import PointClouds, load_unit_points, scene_rows
from dexdata.errors import AssetError, ConfigError, DexdataError
from dexdata.debias.stage import run_debias

SCALES = [SCALE_M]


def _successes(hand, object_dir, targets):
    """Grasps of one object, each pointing straight at one of ``targets`` (point indices), in the
    object's first stable pose."""
    p = pq.read_table(object_dir / "stable" / "stable_poses.parquet").to_pylist()[0]
    pos, quat = np.asarray(p["pos_table_m"]), np.asarray(p["quat_wxyz_table"])
    rot = quat_wxyz_to_matrix(quat)[0]
    cloud = load_unit_points(object_dir)
    pts_w, nrm_w = cloud[:, :3] * SCALE_M @ rot.T + pos, cloud[:, 3:] @ rot.T
    rows = []
    for k in targets:
        root_pos, root_quat = pose_pointing_at(hand, pts_w[k], -nrm_w[k], mid_joints(hand), 0.05)
        rows.append({"object_id": object_dir.name, "pose_id": int(p["pose_id"]), "object_pos_world_m": pos,
                     "object_quat_wxyz_world": quat, "root_pos_world_m": root_pos,
                     "root_quat_wxyz_world": root_quat, "q": mid_joints(hand)})
    return grasp_rows_table(hand, rows)


def _facing_up(object_dir, n):
    """``n`` point indices whose normal points up in the first stable pose (reachable, on top)."""
    p = pq.read_table(object_dir / "stable" / "stable_poses.parquet").to_pylist()[0]
    rot = quat_wxyz_to_matrix(np.asarray(p["quat_wxyz_table"]))[0]
    nrm = load_unit_points(object_dir)[:, 3:] @ rot.T
    return np.flatnonzero(nrm[:, 2] > 0.7)[:n]


@pytest.fixture(scope="module")
def setup(debias_objects, heading_hand):
    hand = heading_hand("inspire")
    easy, hard = sorted(debias_objects)  # t-box-0000 gets the successes, t-cylinder-0001 none
    targets = np.repeat(_facing_up(debias_objects[easy], 3), [6, 3, 1])
    return hand, debias_objects, easy, hard, _successes(hand, debias_objects[easy], targets), targets


def test_conditions_table_shape_allocation_and_frames(setup):
    hand, dirs, easy, hard, successes, targets = setup
    table = debias_conditions(successes, list(dirs.values()), hand, 40, np.random.default_rng(0), SCALES,
                              poses_per_scale=2)
    assert schema.validate_table(table, schema.CONDITIONS) == []
    assert table.num_rows == 40 and table.column("proposal_id").to_pylist() == list(range(40))
    per_obj = {o: table.column("object_id").to_pylist().count(o) for o in (easy, hard)}
    assert per_obj[hard] > per_obj[easy] >= 1  # 0 successes vs 10: weights 1 vs 1/11
    rows = table.to_pylist()
    assert {r["object_successes"] for r in rows if r["object_id"] == easy} == {10}
    for r in rows:
        rot = quat_wxyz_to_matrix(np.asarray(r["object_quat_wxyz_world"]))[0]
        unit = load_unit_points(dirs[r["object_id"]])[r["point_index"], :3]
        np.testing.assert_allclose(r["point_obj_m"], unit * r["scale_m"], atol=1e-12)
        np.testing.assert_allclose(r["point_world_m"], rot @ r["point_obj_m"] + r["object_pos_world_m"], atol=1e-12)
        assert r["point_world_m"][2] >= DebiasParams().min_point_height_m  # off the table
        assert r["hand"] == "inspire" and r["scene"] == "table" and r["pose_id"] >= 0
    # the counted points are the ones the successes point at
    counts = {r["point_index"]: r["point_count"] for r in rows if r["object_id"] == easy}
    for k, c in counts.items():
        assert c == int((targets == k).sum())
    assert json.loads(table.schema.metadata[b"dexdata.debias_params"])["point_smoothing"] == 1.0


def test_conditions_favour_points_that_are_rarely_associated(setup):
    hand, dirs, easy, hard, successes, targets = setup
    clouds = PointClouds(list(dirs.values()))
    n = clouds.num_points(easy)
    frequent = np.arange(10)  # ten points seen 61 times each, ninety seen once, the rest never
    idx = np.concatenate([np.repeat(frequent, 60), np.arange(100)])
    counts = point_counts_table({easy: idx}, {easy: n})
    scenes = scene_rows([dirs[easy]], SCALES, "free", 1)
    table = conditions_from_counts(counts, scenes, hand.name, 20_000, np.random.default_rng(1), clouds)
    drawn = np.bincount(np.asarray(table.column("point_index").to_pylist()), minlength=n)
    unseen, once, often = drawn[100:].mean(), drawn[10:100].mean(), drawn[:10].mean()
    assert often * 10 < unseen  # expected ratio 62
    assert 1.6 < unseen / once < 2.5  # weights 1 vs 1/2
    p = {r["point_index"]: r["point_probability"] for r in table.to_pylist()}
    unseen_p = next(v for k, v in p.items() if k >= 100)
    assert all(v == pytest.approx(unseen_p) for k, v in p.items() if k >= 100)
    assert all(v == pytest.approx(unseen_p / 62) for k, v in p.items() if k < 10)


def test_conditions_are_deterministic_for_a_seed(setup):
    hand, dirs, easy, hard, successes, targets = setup
    run = lambda seed: debias_conditions(successes, list(dirs.values()), hand, 25,  # noqa: E731
                                         np.random.default_rng(seed), SCALES)
    a, b, c = run(5), run(5), run(6)
    assert a.equals(b)
    assert a.column("point_index").to_pylist() != c.column("point_index").to_pylist()


def test_free_space_scenes_and_zero_proposals(setup):
    hand, dirs, easy, hard, successes, targets = setup
    table = debias_conditions(successes, list(dirs.values()), hand, 12, np.random.default_rng(0), SCALES,
                              scene="free")
    assert set(table.column("pose_id").to_pylist()) == {-1}
    np.testing.assert_allclose(table.column("point_world_m").to_pylist(), table.column("point_obj_m").to_pylist())
    empty = debias_conditions(successes, list(dirs.values()), hand, 0, np.random.default_rng(0), SCALES)
    assert empty.num_rows == 0 and schema.validate_table(empty, schema.CONDITIONS) == []


def test_successes_of_an_unknown_object_are_an_error(setup):
    hand, dirs, easy, hard, successes, targets = setup
    with pytest.raises(DexdataError, match=f"object '{easy}' is not among"):
        debias_conditions(successes, [dirs[hard]], hand, 5, np.random.default_rng(0), SCALES)


def test_missing_point_cloud_is_an_asset_error(setup, tmp_path):
    import shutil

    hand, dirs, easy, hard, successes, targets = setup
    broken = tmp_path / hard
    shutil.copytree(dirs[hard], broken)
    (broken / "points" / "points.npy").unlink()
    with pytest.raises(AssetError, match=f"{hard}/points/points.npy"):
        debias_conditions(successes, [dirs[easy], broken], hand, 5, np.random.default_rng(0), SCALES)


def test_params_from_config_reject_unknown_keys_and_bad_values():
    assert DebiasParams.from_config({"point_smoothing": 0.5}).point_smoothing == 0.5
    with pytest.raises(ConfigError, match="unknown keys"):
        DebiasParams.from_config({"smoothing": 1.0})
    with pytest.raises(ConfigError, match="debias.point_smoothing"):
        DebiasParams.from_config({"point_smoothing": 0})
    with pytest.raises(ConfigError, match="debias.min_proposals_per_object"):
        DebiasParams.from_config({"min_proposals_per_object": -1})


def test_select_successes_keeps_labelled_grasps_in_order(setup):
    hand, dirs, easy, hard, successes, targets = setup
    keys = ["object_id", "scale_m", "pose_id", "hand", "grasp_id"]
    labels = successes.select(keys).append_column("success", pa.array([i % 3 != 0 for i in range(10)]))
    labels = labels.take(list(range(9, -1, -1)))  # order does not matter
    chosen = select_successes(successes, labels)
    assert chosen.column("grasp_id").to_pylist() == [1, 2, 4, 5, 7, 8]
    assert chosen.schema.metadata == successes.schema.metadata


def test_run_debias_writes_every_output(setup, tmp_path):
    hand, dirs, easy, hard, successes, targets = setup
    from dexdata.config import REPO_ROOT
    from dexdata.hands import stage as hand_stage
    from dexdata.hands.registry import builtin_hand_entries

    hand_dir = tmp_path / "hand"
    hand_stage.build_hand_model("inspire", builtin_hand_entries()["inspire"], REPO_ROOT, hand_dir / "model")
    pq.write_table(successes.slice(0, 6), tmp_path / "a.parquet")
    pq.write_table(successes.slice(6), tmp_path / "b.parquet")
    labels = successes.select(["object_id", "scale_m", "pose_id", "hand", "grasp_id"]).append_column(
        "success", pa.array([True] * 9 + [False]))
    pq.write_table(labels, tmp_path / "labels.parquet")
    assert read_grasp_tables([tmp_path / "a.parquet", tmp_path / "b.parquet"]).num_rows == 10
    out = tmp_path / "out"
    summary = run_debias([tmp_path / "a.parquet", tmp_path / "b.parquet"], list(dirs.values()), hand_dir, 30, 0, 1,
                         {"scales": SCALES, "scene": "table", "poses_per_scale": 1}, {"point_smoothing": 2.0},
                         out / "conditions.parquet", out / "counts.parquet", out / "associated.parquet",
                         out / "summary.json", label_paths=[tmp_path / "labels.parquet"])
    cond = pq.read_table(out / "conditions.parquet")
    assert cond.num_rows == 30 and summary["successes"] == 9 and summary["proposals"] == 30
    assert pq.read_table(out / "associated.parquet").num_rows == 9
    counts = pq.read_table(out / "counts.parquet")
    assert dict(zip(counts.column("object_id").to_pylist(), counts.column("num_successes").to_pylist())) == \
        {easy: 9, hard: 0}
    assert json.loads((out / "summary.json").read_text())["params"]["point_smoothing"] == 2.0
    # the same inputs and seed give the same bytes of data
    again = run_debias([tmp_path / "a.parquet", tmp_path / "b.parquet"], list(dirs.values()), hand_dir, 30, 0, 1,
                       {"scales": SCALES}, {"point_smoothing": 2.0}, tmp_path / "again.parquet",
                       label_paths=[tmp_path / "labels.parquet"])
    assert pq.read_table(tmp_path / "again.parquet").equals(cond) and again["proposals"] == 30
    with pytest.raises(DexdataError, match="grasp table not found"):
        read_grasp_tables([tmp_path / "nope.parquet"])
