"""The per-object steps on real components: repair, CoACD, point clouds, SAPIEN stable poses."""

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from dexdata.assets import schema

from dexdata.assets import stage as asset_stage
from dexdata.assets.stable import check_object_poses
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
    check_object_poses(d / "prepared", d / "coacd", list(scales), OBJ["stable_poses"], OBJ["sim"], d / "stable")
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


def test_irregular_hole_is_remeshed_then_decimated_and_recorded(tmp_path):
    box = trimesh.creation.box((1, 1, 1))
    for _ in range(5):
        box = box.subdivide()
    sel = np.argsort(np.linalg.norm(box.triangles_center - [0.5, 0.03, 0.01], axis=1))[:3]  # 5-edge hole
    path = tmp_path / "holed.obj"
    trimesh.Trimesh(box.vertices, np.delete(box.faces, sel, axis=0)).export(path)
    spec = ObjectSpec("m-holed", "mesh_dir", str(path), files=(str(path),))
    status = asset_stage.prepare_object(spec, {**OBJ["repair"], "max_faces": 3000}, tmp_path / "prepared")
    assert status["status"] == "ok" and status["remeshed"] and status["repair"]["decimated"]
    assert status["repair"]["remesh_reason"].startswith("not closed:")
    mesh = folders.load_unit_mesh(tmp_path / "prepared")
    assert mesh.is_watertight and len(mesh.faces) <= 3000


def test_non_manifold_pair_is_repaired_locally(tmp_path):
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation((1, 1, 0))  # shares one edge with a: not a manifold
    path = tmp_path / "pair.obj"
    trimesh.util.concatenate([a, b]).export(path)
    spec = ObjectSpec("m-pair", "mesh_dir", str(path), files=(str(path),))
    status = asset_stage.prepare_object(spec, OBJ["repair"], tmp_path / "prepared")
    assert status["status"] == "ok" and not status["remeshed"] and status["num_faces"] == 24
    assert status["repair"]["nonmanifold_edges"] == 1


def _sliver_box():
    """A watertight 50-face box with one zero-area face (see tests/unit/objects/test_repair.py)."""
    box = trimesh.creation.box((0.1, 0.08, 0.06)).subdivide()
    v, f = np.array(box.vertices), [list(x) for x in box.faces]
    a, b, d = f[0]
    c = len(v)
    v = np.vstack([v, 0.5 * (v[a] + v[b])])
    f[0] = [a, c, d]
    f += [[c, b, d], [a, b, c]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def _fin_box():
    """A closed box with a one-sided fin (two triangles) on one top edge: a non-manifold edge."""
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    v, f = np.array(box.vertices), np.array(box.faces)
    ia = int(np.flatnonzero(np.all(np.isclose(v, [-0.05, -0.05, 0.05]), axis=1))[0])
    ib = int(np.flatnonzero(np.all(np.isclose(v, [0.05, -0.05, 0.05]), axis=1))[0])
    n = len(v)
    v = np.vstack([v, [[-0.05, -0.05, 0.13], [0.05, -0.05, 0.13]]])
    return trimesh.Trimesh(v, np.vstack([f, [[ia, ib, n + 1], [ia, n + 1, n]]]), process=False)


def test_repairs_and_thickness_are_recorded_in_the_objects_table(tmp_path):
    """#13: winding flips, collapsed faces, dropped fins, the recentring offset and the original
    size were only in prepare.json, if anywhere."""
    d = tmp_path / "in"
    d.mkdir()
    sliver = _sliver_box()
    sliver.apply_translation((1.0, 2.0, 3.0))
    sliver.faces[:3] = sliver.faces[:3, ::-1]  # three faces wound the wrong way too
    sliver.export(d / "sliver.obj")
    _fin_box().export(d / "fin.obj")
    specs = enumerate_objects({"sources": [{"type": "mesh_dir", "name": "m", "path": str(d)}]}, 0, "/")
    dirs = [_run_object(s, tmp_path / "objects") for s in specs]
    build_index(dirs, tmp_path, [0.08], 0.2, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                tmp_path / "p.parquet", min_thickness_m=0.002)
    table = pq.read_table(tmp_path / "o.parquet")
    assert not schema.validate_table(table, schema.OBJECTS)
    rows = {r["object_id"]: r for r in table.to_pylist()}
    s, f = rows["m-sliver"], rows["m-fin"]
    assert s["degenerate_faces_collapsed"] == 1 and s["faces_flipped"] == 3 and not s["remeshed"]
    assert s["num_faces"] == 50 and s["source_faces"] == 50 and s["remesh_reason"] == ""
    assert np.allclose(s["recentre_offset"], (-1.0, -2.0, -3.0))
    assert s["source_radius"] == pytest.approx(np.linalg.norm((0.05, 0.04, 0.03)))
    assert s["normalise_scale"] == pytest.approx(1 / s["source_radius"])
    assert np.allclose(s["source_extent"], (0.1, 0.08, 0.06))
    assert s["num_bodies"] == 1 and s["num_source_files"] == 1
    assert s["min_thickness_m"] == pytest.approx(0.06 / s["source_radius"] * 0.08, rel=1e-3)
    assert f["nonmanifold_edges"] == 1 and f["nonmanifold_faces_dropped"] == 2 and f["faces_dropped"] == 2
    assert not f["remeshed"] and f["num_faces"] == 12


def test_thin_plate_is_rejected_with_its_thickness(tmp_path):
    """#13: a plate thinner than any hand can pinch was accepted."""
    path = tmp_path / "plate.stl"
    trimesh.creation.box((0.2, 0.2, 0.002)).export(path)  # 2 mm thick, 0.14 m radius
    spec = ObjectSpec("m-plate", "mesh_dir", str(path), files=(str(path),))
    d = _run_object(spec, tmp_path / "objects", scales=(0.08, 0.2))
    counts = build_index([d], tmp_path, [0.08, 0.2], 0.2, 500.0, tmp_path / "o.parquet",
                         tmp_path / "r.parquet", tmp_path / "p.parquet", min_thickness_m=0.002)
    (rej,) = [r for r in pq.read_table(tmp_path / "r.parquet").to_pylist() if r["stage"] == "thickness"]
    assert rej["scale_m"] == 0.08 and rej["object_id"] == "m-plate" and rej["source"] == str(path)
    assert rej["reason"].startswith("too thin to grasp: 1.13 mm") and "objects.min_thickness_m = 2 mm" in rej["reason"]
    kept = pq.read_table(tmp_path / "o.parquet").to_pylist()  # at 0.2 m it is 2.8 mm thick
    assert [r["scale_m"] for r in kept] == [0.2] and kept[0]["min_thickness_m"] == pytest.approx(0.00283, rel=1e-2)
    assert counts["rejects"] == 1


def test_source_entries_that_are_not_objects_are_reject_rows(tmp_path):
    """#13: they used to vanish; the index writes each one with its reason (stage ``source``)."""
    import os

    from dexdata.objects.sources import enumerate_sources

    d = tmp_path / "in"
    d.mkdir()
    trimesh.creation.box((0.1, 0.1, 0.1)).export(d / "block.obj")
    (d / "notes.txt").write_text("x")
    os.symlink(d / "gone.obj", d / "link.obj")
    (d / "empty").mkdir()
    found = enumerate_sources({"sources": [{"type": "mesh_dir", "name": "m", "path": str(d)}]}, 0, "/")
    skipped = {e.source: {"object_id": e.object_id, "reason": e.reason} for e in found.skipped}
    counts = build_index([], tmp_path, [0.08], 0.2, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                         tmp_path / "p.parquet", skipped=skipped)
    rejects = pq.read_table(tmp_path / "r.parquet")
    assert not schema.validate_table(rejects, schema.REJECTS) and counts["rejects"] == 3
    rows = {os.path.basename(r["source"]): r for r in rejects.to_pylist()}
    assert {k: (r["stage"], r["reason"].split(":")[0].split(" '")[0]) for k, r in rows.items()} == {
        "notes.txt": ("source", "unsupported format"), "link.obj": ("source", "broken link"),
        "empty": ("source", "empty folder")}
    assert all(r["scale_m"] is None for r in rows.values())


def test_folders_prepared_before_schema_1_1_index_with_nulls(tmp_path):
    """Nothing already produced is lost: an object folder without the repair record still indexes."""
    import json

    from dexdata.paths import STATUS_JSON

    spec = enumerate_objects({"sources": [{"type": "procedural", "name": "p", "count": 1}]}, 0, tmp_path)[0]
    d = _run_object(spec, tmp_path / "objects")
    status_path = d / "prepared" / STATUS_JSON["prepared"]
    status = json.loads(status_path.read_text())
    for key in ("normalisation", "num_source_files"):
        status.pop(key)
    for key in ("num_bodies", "degenerate_faces_collapsed", "faces_flipped", "remesh_reason"):
        status["repair"].pop(key)
    status_path.write_text(json.dumps(status))
    build_index([d], tmp_path, [0.08], 0.2, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                tmp_path / "p.parquet", min_thickness_m=0.002)
    (row,) = pq.read_table(tmp_path / "o.parquet").to_pylist()
    assert row["num_bodies"] is None and row["recentre_offset"] is None and row["remesh_reason"] is None
    assert row["source_faces"] == 768 and row["min_thickness_m"] > 0.002


def test_the_prepare_decompose_and_points_steps_import_no_torch_warp_or_engine():
    """Their jobs start on trimesh, CoACD and numpy: ``python -m dexdata.assets prepare|decompose|
    points`` imports dexdata.assets.stage, which leaves the physics (torch, warp, the engine) to the
    stable step's module, dexdata.assets.stable (the probe's control: dexdata.hands.derived, which imports
    torch and warp)."""
    import json
    import subprocess
    import sys

    heavy = ("torch", "warp", "sapien", "mujoco")
    probe = "import json, sys\n{}\nprint(json.dumps(sorted(m for m in {!r} if m in sys.modules)))"
    loaded = [json.loads(subprocess.run([sys.executable, "-c", probe.format(code, heavy)], capture_output=True,
                                        text=True, check=True).stdout.splitlines()[-1])
              for code in ("import dexdata.assets.__main__, dexdata.assets.stage, dexdata.objects.sources",
                           "import dexdata.hands.derived")]
    assert loaded[0] == [], loaded[0]
    assert {"torch", "warp"} <= set(loaded[1]), loaded[1]


def test_forced_split_overrides_the_id_split(tmp_path):
    ids = [f"p-box-{i:04d}" for i in range(200)]
    by_id = {i: split_of(i, 0.2) for i in ids}
    test_id = next(i for i in ids if by_id[i] == "test")
    train_id = next(i for i in ids if by_id[i] == "train")
    forced = {test_id: "train", train_id: "test"}
    assert split_of(test_id, 0.2, forced) == "train" and split_of(train_id, 0.2, forced) == "test"
    assert all(split_of(i, 0.2, forced) == by_id[i] for i in ids if i not in forced)
    with pytest.raises(ValueError, match="forced split 'val' is not one of"):
        split_of(test_id, 0.2, {test_id: "val"})
    # through the index, on a real object folder: test_fraction 0 puts it in train, its source's split in test
    spec = enumerate_objects({"sources": [{"type": "procedural", "name": "p", "count": 1}]}, 0, tmp_path)[0]
    d = _run_object(spec, tmp_path / "objects")
    for forced_splits, want in ((None, "train"), ({spec.object_id: "test"}, "test")):
        build_index([d], tmp_path, [0.08], 0.0, 500.0, tmp_path / "o.parquet", tmp_path / "r.parquet",
                    tmp_path / "p.parquet", forced_splits=forced_splits)
        assert pq.read_table(tmp_path / "o.parquet").column("split").to_pylist() == [want]
