"""evaluate_grasps end to end: a real work folder (allegro model, a sphere object), real Parquet,
real SAPIEN; and the ``dexdata metrics`` command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh

from dexdata import paths
from dexdata.assets import schema as aschema
from dexdata.grasp.schema import grasp_schema, joint_names_of
from dexdata.io import write_parquet
from dexdata.metrics.grasps import METRIC_FIELDS, evaluate_grasps, format_summary, with_metrics

from test_sim_test import HAND, SPHERE_RADIUS_M, build_hand, fingertip_grasp

OBJECT_ID = "test-sphere"


def write_sphere_object(workdir: Path, scale_m: float) -> None:
    obj_dir = paths.work_path(workdir, paths.OBJECT_DIR, object_id=OBJECT_ID)
    unit = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    for sub in ("prepared", "coacd", "points"):
        (obj_dir / sub).mkdir(parents=True, exist_ok=True)
    unit.export(obj_dir / "prepared" / "mesh.obj")
    unit.export(obj_dir / "coacd" / "part_000.obj")
    rng = np.random.default_rng(0)
    d = rng.normal(size=(1024, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.save(obj_dir / "points" / "points.npy", np.c_[d, d].astype(np.float32))
    rel = obj_dir.relative_to(workdir)
    row = {
        "object_id": OBJECT_ID, "scale_m": scale_m, "source_type": "procedural", "source": "test", "split": "test",
        "remeshed": False, "mesh_path": str(rel / "prepared" / "mesh.obj"), "coacd_dir": str(rel / "coacd"),
        "num_convex_parts": 1, "points_path": str(rel / "points" / "points.npy"),
        "num_vertices": len(unit.vertices), "num_faces": len(unit.faces), "volume_m3": unit.volume * scale_m**3,
        "mass_kg": 0.1, "center_of_mass_obj": [0.0, 0.0, 0.0], "inertia_obj": [0.0] * 9,
        "bbox_extent_m": [2 * scale_m] * 3, "num_stable_poses": 1,
    }
    write_parquet(paths.work_path(workdir, paths.OBJECTS_INDEX), aschema.to_table([row], aschema.OBJECTS))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """(workdir, grasp table): one good grasp, one 30 cm away, one rotated copy of the good one."""
    workdir = tmp_path_factory.mktemp("work")
    model_dir = build_hand(paths.work_path(workdir, paths.HAND_MODEL_DIR, hand=HAND))
    write_sphere_object(workdir, SPHERE_RADIUS_M)
    q, center = fingertip_grasp(model_dir)
    from dexdata.hands.folders import load_model_dir

    _, model, _ = load_model_dir(model_dir)
    names = list(model.actuated)
    # free-space convention: object at the world origin; hand root at -center
    rot = trimesh.transformations.rotation_matrix(0.9, [0, 1, 0])
    qw = trimesh.transformations.quaternion_from_matrix(rot)  # wxyz
    rows = []
    for k, (root_pos, root_quat) in enumerate([
        (-center, [1.0, 0.0, 0.0, 0.0]),
        (-center + [0.0, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0]),
        ((rot[:3, :3] @ -center), list(qw)),
    ]):
        rows.append({
            "object_id": OBJECT_ID, "scale_m": SPHERE_RADIUS_M, "pose_id": -1, "scene": "free", "hand": HAND,
            "grasp_id": k, "object_pos_world_m": [0.0, 0.0, 0.0], "object_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0],
            "root_pos_world_m": [float(v) for v in root_pos], "root_quat_wxyz_world": [float(v) for v in root_quat],
            "joint_pos_rad": [float(v) for v in q], "contact_ids": [], "e_fc": 0.0, "e_dis": 0.0, "e_sdf": 0.0,
            "e_self": 0.0, "e_joint": 0.0, "energy": 0.0,
        })
    table = pa.Table.from_pylist(rows, schema=grasp_schema({HAND: names}))
    return workdir, table


def test_metrics_of_good_far_and_rotated_grasps(work):
    workdir, table = work
    df, summary = evaluate_grasps(table, workdir, {}, simulate=True)
    assert df["sim_success_all6"].tolist() == [True, False, True]
    assert df["sim_success_any"].tolist() == [True, False, True]
    assert df["sim_hold_dirs"][1] == [False] * 6
    assert df["q1"][0] > 0.0 and df["q1"][2] > 0.0 and df["q1"][1] == 0.0
    assert df["q1_contacts"][0] >= 4 and df["q1_contacts"][1] == 0
    assert df["q1"][2] == pytest.approx(df["q1"][0], rel=0.05)  # same grasp, rotated frame
    assert df["max_penetration_m"][1] == 0.0
    assert df["max_penetration_m"][0] < 0.005
    s = summary["hands"][HAND]
    assert s["num_grasps"] == 3
    assert s["sr_all6"] == pytest.approx(2 / 3) and s["sr_any"] == pytest.approx(2 / 3)
    assert s["pen_max_mm"] == pytest.approx(df["max_penetration_m"].max() * 1e3)
    assert s["h_mean"] == 0.0 and s["h_std"] == 0.0  # three copies of one joint vector
    assert s["sim_ms_per_grasp"] > 0
    text = format_summary(summary)
    assert HAND in text and "66.7" in text


def test_labels_do_not_depend_on_the_batch_order_or_shard(work):
    """Issue #13: the seed stage tests each shard's grasps in one call, `dexdata metrics` all of
    them in another; a grasp's label must be the same in both, and so the SRs. Six grasps (the
    three above and the good one shifted by 1-3 mm) in one batch, reversed, and in two shards."""
    from dexdata.seed.summary import combine_summaries

    workdir, table = work
    rows = table.to_pylist()
    for k, dz in enumerate((0.001, -0.002, 0.003)):
        extra = dict(rows[0], grasp_id=10 + k)
        extra["root_pos_world_m"] = [rows[0]["root_pos_world_m"][0], rows[0]["root_pos_world_m"][1] + dz / 2,
                                     rows[0]["root_pos_world_m"][2] + dz]
        rows.append(extra)
    six = pa.Table.from_pylist(rows, schema=table.schema)
    cols = ["grasp_id", "sim_hold_dirs", "sim_success_all6", "sim_success_any"]

    def labels(t):
        df, summary = evaluate_grasps(t, workdir, {}, simulate=True)
        return sorted(tuple(tuple(v) if isinstance(v, list) else v for v in r) for r in df[cols].values.tolist()), summary

    whole, summary = labels(six)
    assert labels(six.take(list(range(5, -1, -1))))[0] == whole
    first, s1 = labels(six.slice(0, 3))
    second, s2 = labels(six.slice(3))
    assert sorted(first + second) == whole
    shard_paths = []
    for i, s in enumerate((s1, s2)):
        path = workdir / f"shard-{i}.json"
        path.write_text(json.dumps({"hand": HAND, "metrics": s}))
        shard_paths.append(path)
    combined = combine_summaries(shard_paths, workdir / "summary.json")[HAND]
    for key in ("sr_all6", "sr_any"):
        assert combined[key] == pytest.approx(summary["hands"][HAND][key], abs=1e-12)


def test_no_sim_limit_dataframe_and_parquet_roundtrip(work, tmp_path):
    workdir, table = work
    df, summary = evaluate_grasps(table.to_pandas(), workdir, {}, simulate=False, limit=2)
    assert len(df) == 2 and df["sim_success_all6"].isna().all()
    assert summary["hands"][HAND]["sr_all6"] is None
    out = with_metrics(table, df)
    write_parquet(tmp_path / "g.parquet", out)
    back = pq.read_table(tmp_path / "g.parquet")
    assert back.num_rows == 2
    assert joint_names_of(back.schema) == joint_names_of(table.schema)
    for f in METRIC_FIELDS:
        assert back.schema.field(f.name).type == f.type
        assert back.schema.field(f.name).metadata[b"unit"] == f.metadata[b"unit"]
    assert back.column("max_penetration_m").to_pylist() == pytest.approx(df["max_penetration_m"].tolist())


def test_bad_tables_are_clear_errors(work):
    workdir, table = work
    df = table.to_pandas()
    with pytest.raises(ValueError, match=r"root_quat_wxyz_world.*joint_pos_rad"):
        evaluate_grasps(df.drop(columns=["root_quat_wxyz_world", "joint_pos_rad"]), workdir, {}, simulate=False)
    bad = df.copy()
    bad.at[1, "root_pos_world_m"] = np.array([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="row 1.*root_pos_world_m"):
        evaluate_grasps(bad, workdir, {}, simulate=False)
    bad = df.copy()
    bad.at[2, "object_id"] = "no-such-object"
    with pytest.raises(ValueError, match="'no-such-object'"):
        evaluate_grasps(bad, workdir, {}, simulate=False)
    bad = df.copy()
    bad["scale_m"] = 0.5
    with pytest.raises(ValueError, match="no scale 0.5"):
        evaluate_grasps(bad, workdir, {}, simulate=False)
    bad = df.copy()
    bad["hand"] = "nohand"
    with pytest.raises(ValueError, match="no hand model"):
        evaluate_grasps(bad, workdir, {}, simulate=False)
    bad = df.copy()
    bad["joint_pos_rad"] = [np.zeros(3)] * len(bad)
    with pytest.raises(ValueError, match="16 actuated joints"):
        evaluate_grasps(bad, workdir, {}, simulate=False)
    with pytest.raises(FileNotFoundError, match="objects index"):
        evaluate_grasps(df, workdir / "elsewhere", {}, simulate=False)


def test_joint_names_metadata_reorders_values(work):
    workdir, table = work
    names = joint_names_of(table.schema)[HAND]
    perm = np.arange(len(names))[::-1]
    df = table.to_pandas()
    df["joint_pos_rad"] = [np.asarray(v)[perm] for v in df["joint_pos_rad"]]
    t2 = pa.Table.from_pandas(df, schema=grasp_schema({HAND: [names[i] for i in perm]}), preserve_index=False)
    ref, _ = evaluate_grasps(table, workdir, {}, simulate=False, limit=1)
    got, _ = evaluate_grasps(t2, workdir, {}, simulate=False, limit=1)
    assert got["q1"][0] == pytest.approx(ref["q1"][0])
    assert got["max_penetration_m"][0] == pytest.approx(ref["max_penetration_m"][0])


def test_cli_prints_the_summary(work, tmp_path, capsys):
    from dexdata.cli import main

    workdir, table = work
    path = tmp_path / "grasps.parquet"
    write_parquet(path, table)
    rc = main(["metrics", str(path), "--workdir", str(workdir), "--no-sim", "--limit", "2",
               "--out", str(tmp_path / "out.parquet"), "--json", str(tmp_path / "s.json")])
    out = capsys.readouterr().out
    assert rc == 0
    assert HAND in out and "grasps" in out
    assert pq.read_table(tmp_path / "out.parquet").num_rows == 2
    assert json.loads((tmp_path / "s.json").read_text())["hands"][HAND]["num_grasps"] == 2
    assert main(["metrics", str(tmp_path / "missing.parquet"), "--workdir", str(workdir)]) == 1


def test_object_without_surface_points_is_a_clear_error(work, tmp_path):
    import shutil

    workdir, table = work
    other = tmp_path / "work"
    shutil.copytree(workdir, other)
    cloud = paths.work_path(other, paths.OBJECT_POINTS_DIR, object_id=OBJECT_ID) / "points.npy"
    np.save(cloud, np.zeros((0, 6), np.float32))
    with pytest.raises(ValueError, match=r"no surface points"):
        evaluate_grasps(table, other, {}, simulate=False)
