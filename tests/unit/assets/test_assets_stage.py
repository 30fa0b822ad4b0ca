"""The per-object steps on real components: repair, CoACD, point clouds, SAPIEN stable poses."""

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from dexdata.assets import schema

from dexdata.assets import stage as asset_stage
from dexdata.objects import folders
from dexdata.assets.index import build_index, split_of
from dexdata.objects.sources import ObjectSpec, enumerate_objects
from dexdata.config import load_config

CFG = load_config()
OBJ = CFG["objects"]
FAST_COACD = {**OBJ["coacd"], "preprocess_resolution": 30, "resolution": 1000, "mcts_iterations": 40,
              "mcts_nodes": 10, "mcts_max_depth": 2, "max_convex_hull": 8}


def _run_object(spec, root, scales=(0.08,)):
    d = root / spec.object_id
    asset_stage.prepare_object(spec, OBJ["repair"], d / "prepared")
    asset_stage.decompose_object(d / "prepared", FAST_COACD, 0, d / "coacd")
    asset_stage.sample_object_points(d / "prepared", {"num_points": 128, "oversample": 4}, 0, d / "points")
    asset_stage.check_object_poses(d / "prepared", d / "coacd", list(scales), OBJ["stable_poses"], OBJ["sim"], d / "stable")
    return d


def test_box_goes_through_every_step(tmp_path):
    spec = enumerate_objects({"sources": [{"type": "procedural", "name": "p", "count": 1}]}, 0, tmp_path)[0]
    d = _run_object(spec, tmp_path, scales=(0.06, 0.15))
    prep = folders.read_status(d / "prepared", "prepared")
    assert prep["status"] == "ok"
    mesh = folders.load_unit_mesh(d / "prepared")
    assert mesh.is_watertight
    assert np.isclose(np.linalg.norm(mesh.vertices, axis=1).max(), 1.0, atol=1e-6)
    parts = folders.load_convex_parts(d / "coacd")
    assert len(parts) >= 1
    cloud = np.load(d / "points" / folders.POINTS_FILE)
    assert cloud.shape == (128, 6) and cloud.dtype == np.float32
    assert np.allclose(np.linalg.norm(cloud[:, 3:], axis=1), 1.0, atol=1e-5)
    # points lie on the surface
    _, dist, _ = trimesh.proximity.closest_point(mesh, cloud[:, :3].astype(np.float64))
    assert dist.max() < 1e-4
    poses = pq.read_table(d / "stable" / folders.POSES_FILE)
    assert not schema.validate_table(poses, schema.STABLE_POSES)
    rows = poses.to_pylist()
    assert {r["scale_m"] for r in rows} == {0.06, 0.15}
    assert all(r["stable"] for r in rows)  # a box rests on any face
    for r in rows:
        assert r["sim_translation_m"] < 0.01 and r["sim_rotation_deg"] < 5.0


def test_point_cloud_is_deterministic(tmp_path):
    spec = enumerate_objects({"sources": [{"type": "procedural", "name": "p", "count": 2}]}, 0, tmp_path)[1]
    d = tmp_path / "o"
    asset_stage.prepare_object(spec, OBJ["repair"], d / "prepared")
    asset_stage.sample_object_points(d / "prepared", {"num_points": 64, "oversample": 4}, 0, d / "a")
    asset_stage.sample_object_points(d / "prepared", {"num_points": 64, "oversample": 4}, 0, d / "b")
    assert (d / "a" / folders.POINTS_FILE).read_bytes() == (d / "b" / folders.POINTS_FILE).read_bytes()


def test_farthest_point_sample_spreads():
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.normal(0, 0.01, (500, 3)), [[1.0, 0, 0], [-1.0, 0, 0]]])
    idx = asset_stage.farthest_point_sample(pts, 3, np.random.default_rng(1))
    assert {500, 501} <= set(idx.tolist())


def test_sphere_has_no_stable_pose_and_is_rejected(tmp_path):
    d = tmp_path / "ball"
    sphere = trimesh.creation.icosphere(subdivisions=3)
    sphere.export(tmp_path / "ball.obj")
    spec = ObjectSpec("m-ball", "mesh_dir", str(tmp_path / "ball.obj"), files=(str(tmp_path / "ball.obj"),))
    d = _run_object(spec, tmp_path)
    counts = build_index([d], tmp_path, [0.08], 0.2, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                         tmp_path / "p.parquet")
    assert counts["items"] == 0
    rej = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert rej[0]["stage"] == "stable_poses" and rej[0]["scale_m"] == 0.08


def test_bad_files_are_rejected_with_reason_and_run_goes_on(mesh_dir, tmp_path):
    specs = enumerate_objects({"sources": [{"type": "mesh_dir", "name": "m", "path": str(mesh_dir)}]}, 0, "/")
    root = tmp_path / "objects"
    dirs = [_run_object(s, root) for s in specs]
    counts = build_index(dirs, tmp_path, [0.08], 0.2, 500.0, tmp_path / "objects.parquet",
                         tmp_path / "rejects.parquet", tmp_path / "poses.parquet")
    objects = pq.read_table(tmp_path / "objects.parquet")
    rejects = pq.read_table(tmp_path / "rejects.parquet")
    assert not schema.validate_table(objects, schema.OBJECTS)
    assert not schema.validate_table(rejects, schema.REJECTS)
    assert sorted(objects.column("object_id").to_pylist()) == ["m-block", "m-can"]
    by_id = {r["object_id"]: r for r in rejects.to_pylist()}
    assert set(by_id) == {"m-empty", "m-garbage", "m-nan"}
    for oid, r in by_id.items():
        assert r["stage"] == "load" and r["source"].endswith(oid[2:] + ".obj") and r["reason"]
    assert "nan" in by_id["m-nan"]["reason"].lower() or "finite" in by_id["m-nan"]["reason"].lower()
    assert counts == {"objects": 5, "items": 2, "rejects": 3}
    row = objects.to_pylist()[0]
    assert row["mass_kg"] > 0 and row["volume_m3"] > 0 and len(row["inertia_obj"]) == 9
    assert max(row["bbox_extent_m"]) <= 2 * 0.08 + 1e-9


def test_split_depends_on_object_id_only():
    ids = [f"p-box-{i:04d}" for i in range(2000)]
    splits = [split_of(i, 0.2) for i in ids]
    assert splits == [split_of(i, 0.2) for i in ids]
    assert 0.15 < splits.count("test") / len(ids) < 0.25
    assert all(split_of(i, 0.0) == "train" for i in ids[:50])


def test_bad_geometry_and_extreme_sizes(tmp_path):
    """Open, single-triangle, 10 m and 1 mm meshes: the first two are rejected, the sizes are not."""
    d = tmp_path / "in"
    d.mkdir()
    (d / "triangle.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    sheet = trimesh.creation.box((1, 1, 1))
    sheet.update_faces(sheet.face_normals[:, 2] > 0.5)  # only the top face: an open sheet
    sheet.remove_unreferenced_vertices()
    sheet.export(d / "sheet.obj")
    trimesh.creation.box((10.0, 6.0, 4.0)).export(d / "huge.stl")
    trimesh.creation.box((0.001, 0.0006, 0.0004)).export(d / "tiny.stl")
    specs = enumerate_objects({"sources": [{"type": "mesh_dir", "name": "m", "path": str(d)}]}, 0, "/")
    root = tmp_path / "objects"
    dirs = [_run_object(s, root) for s in specs]
    build_index(dirs, tmp_path, [0.08], 0.2, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                tmp_path / "p.parquet")
    rejects = {r["object_id"]: r for r in pq.read_table(tmp_path / "r.parquet").to_pylist()}
    assert set(rejects) == {"m-triangle", "m-sheet"}
    for r in rejects.values():
        assert r["stage"] == "repair" and r["source"].startswith(str(d)) and r["reason"]
    objects = pq.read_table(tmp_path / "o.parquet").to_pandas()
    assert set(objects["object_id"]) == {"m-huge", "m-tiny"}
    huge = folders.read_status(root / "m-huge" / "prepared", "prepared")
    tiny = folders.read_status(root / "m-tiny" / "prepared", "prepared")
    assert huge["original_radius"] > 5 and tiny["original_radius"] < 0.001
    # both are normalised to the same unit radius: same proportions, same bounding box
    assert np.allclose(huge["bbox_extent_unit"], tiny["bbox_extent_unit"], rtol=1e-3)


def test_rerun_of_a_step_never_corrupts_the_previous_output(tmp_path, monkeypatch):
    spec = enumerate_objects({"sources": [{"type": "procedural", "name": "p", "count": 1}]}, 0, tmp_path)[0]
    d = tmp_path / "o"
    asset_stage.prepare_object(spec, OBJ["repair"], d / "prepared")
    asset_stage.sample_object_points(d / "prepared", {"num_points": 64, "oversample": 4}, 0, d / "points")
    good = (d / "points" / folders.POINTS_FILE).read_bytes()

    def boom(*a, **k):
        raise RuntimeError("killed mid-step")

    monkeypatch.setattr(asset_stage, "farthest_point_sample", boom)
    with pytest.raises(RuntimeError):
        asset_stage.sample_object_points(d / "prepared", {"num_points": 64, "oversample": 4}, 0, d / "points")
    assert (d / "points" / folders.POINTS_FILE).read_bytes() == good
    assert sorted(p.name for p in d.iterdir()) == ["points", "prepared"]


def test_non_manifold_mesh_is_remeshed_then_decimated(tmp_path):
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation((1, 1, 0))  # shares one edge with a: not a manifold
    path = tmp_path / "pair.obj"
    trimesh.util.concatenate([a, b]).export(path)
    spec = ObjectSpec("m-pair", "mesh_dir", str(path), files=(str(path),))
    status = asset_stage.prepare_object(spec, {**OBJ["repair"], "max_faces": 3000}, tmp_path / "prepared")
    assert status["status"] == "ok" and status["remeshed"] and status["repair"]["decimated"]
    mesh = folders.load_unit_mesh(tmp_path / "prepared")
    assert mesh.is_watertight and len(mesh.faces) <= 3000
