import os

import pytest
import trimesh

from dexdata.config import check_config, load_config
from dexdata.objects.sources import ObjectSpec, enumerate_objects, enumerate_sources, load_source_mesh, source_problems
from dexdata.errors import AssetError, ConfigError


def test_procedural_ids_and_seeds_are_stable(tmp_path):
    from dexdata.objects.procedural import FAMILIES

    assert len(FAMILIES) >= 12
    cfg = {"sources": [{"type": "procedural", "name": "p", "count": len(FAMILIES) + 1, "families": "all"}]}
    a = enumerate_objects(cfg, 0, tmp_path)
    b = enumerate_objects(cfg, 0, tmp_path)
    assert [s.object_id for s in a] == [s.object_id for s in b]
    assert len({s.family for s in a}) == len(FAMILIES)  # cycles through every family
    assert a[0].object_id.startswith("p-box-0000")
    assert a[0].seed != enumerate_objects(cfg, 1, tmp_path)[0].seed
    m1, m2 = load_source_mesh(a[5]), load_source_mesh(b[5])
    assert m1.vertices.tobytes() == m2.vertices.tobytes()


def test_mesh_dir_one_object_per_file_or_folder(mesh_dir):
    specs = enumerate_objects({"sources": [{"type": "mesh_dir", "name": "m", "path": str(mesh_dir)}]}, 0, "/")
    ids = [s.object_id for s in specs]
    assert ids == ["m-block", "m-can", "m-empty", "m-garbage", "m-nan"]
    can = specs[1]
    assert can.files[0].endswith("can/can.obj")
    assert load_source_mesh(specs[0]).is_watertight


def test_dexgraspnet_layout(tmp_path):
    import trimesh

    for code in ("core-bottle-1", "sem-Car-2"):
        d = tmp_path / code / "coacd"
        d.mkdir(parents=True)
        trimesh.creation.box().export(d / "decomposed.obj")
    specs = enumerate_objects({"sources": [{"type": "dexgraspnet", "name": "dgn", "path": str(tmp_path)}]}, 0, "/")
    assert [s.object_id for s in specs] == ["dgn-core-bottle-1", "dgn-sem-Car-2"]
    assert specs[0].source.endswith("core-bottle-1/coacd/decomposed.obj")


def test_missing_folder_names_path(tmp_path):
    with pytest.raises(AssetError, match="nowhere"):
        enumerate_objects({"sources": [{"type": "mesh_dir", "name": "m", "path": str(tmp_path / "nowhere")}]}, 0, "/")


def test_duplicate_ids_rejected(tmp_path):
    cfg = {"sources": [{"type": "procedural", "name": "p", "count": 1},
                       {"type": "procedural", "name": "p", "count": 1}]}
    with pytest.raises(ConfigError, match="duplicate object id"):
        enumerate_objects(cfg, 0, tmp_path)


def _src(path, **extra):
    return {"sources": [{"type": "mesh_dir", "name": "m", "path": str(path), **extra}]}


@pytest.fixture
def messy_dir(tmp_path):
    """One good mesh and one of each entry that used to vanish without a trace."""
    d = tmp_path / "messy"
    d.mkdir()
    trimesh.creation.box().export(d / "block.obj")
    (d / "notes.txt").write_text("not a mesh")
    os.symlink(d / "gone.obj", d / "link.obj")  # dangling
    (d / "hollow").mkdir()
    (d / "hollow" / "readme.md").write_text("no mesh here")
    (d / "pair").mkdir()
    trimesh.creation.box().export(d / "pair" / "a.obj")
    trimesh.creation.icosphere().export(d / "pair" / "b.stl")
    return d


def test_every_entry_is_an_object_or_a_skipped_entry_with_its_reason(messy_dir):
    """#13: unsupported files, broken links and empty or crowded sub-folders got no row at all."""
    found = enumerate_sources(_src(messy_dir), 0, "/")
    assert [s.object_id for s in found.objects] == ["m-block"]
    why = {os.path.basename(e.source): e.reason for e in found.skipped}
    assert set(why) == {"notes.txt", "link.obj", "hollow", "pair"}
    assert why["notes.txt"].startswith("unsupported format '.txt'")
    assert why["link.obj"].startswith("broken link") and "gone.obj" in why["link.obj"]
    assert why["hollow"].startswith("empty folder") and "1 other file" in why["hollow"]
    assert why["pair"].startswith("several meshes in one sub-folder") and "a.obj, b.stl" in why["pair"]
    assert all(e.object_id.startswith("m-") for e in found.skipped)


def test_material_and_texture_files_belong_to_their_mesh(tmp_path):
    """An OBJ's .mtl and textures are the mesh's companions (recorded on its spec), not rejects;
    a loose image nothing names is still an unsupported-format reject."""
    d = tmp_path / "meshes"
    d.mkdir()
    body = trimesh.exchange.obj.export_obj(trimesh.creation.box())
    (d / "mug.obj").write_text("mtllib mug.mtl\n" + body)
    (d / "mug.mtl").write_text("newmtl m\nmap_Kd mug_albedo.png\n")
    (d / "mug_albedo.png").write_bytes(b"\x89PNG")
    (d / "can.obj").write_text(body)
    (d / "can.jpg").write_bytes(b"jpg")  # same stem as a mesh
    (d / "poster.png").write_bytes(b"\x89PNG")  # nobody's
    found = enumerate_sources(_src(d), 0, "/")
    specs = {s.object_id: s for s in found.objects}
    assert sorted(specs) == ["m-can", "m-mug"]
    assert [os.path.basename(f) for f in specs["m-mug"].extra["companion_files"]] == ["mug.mtl", "mug_albedo.png"]
    assert [os.path.basename(f) for f in specs["m-can"].extra["companion_files"]] == ["can.jpg"]
    assert [(os.path.basename(e.source), e.reason.split(":")[0]) for e in found.skipped] == [
        ("poster.png", "unsupported format '.png'")]
    back = ObjectSpec.from_dict(specs["m-mug"].as_dict())
    assert back == specs["m-mug"]
    assert specs["m-mug"].files == (str(d / "mug.obj"),)  # companions do not rerun the geometry


def test_multi_part_sub_folder_is_one_object_when_declared(messy_dir):
    found = enumerate_sources(_src(messy_dir, multi_part=True), 0, "/")
    pair = next(s for s in found.objects if s.object_id == "m-pair")
    assert [os.path.basename(f) for f in pair.files] == ["a.obj", "b.stl"]
    assert "pair" not in {os.path.basename(e.source) for e in found.skipped}


def test_a_source_without_any_object_is_a_config_error_naming_it(tmp_path):
    d = tmp_path / "junk"
    d.mkdir()
    (d / "a.txt").write_text("x")
    os.symlink(d / "nowhere.stl", d / "b.stl")
    with pytest.raises(ConfigError, match=r"objects.sources.0 \(m: .*junk\): the source yields no object") as err:
        enumerate_objects(_src(d), 0, "/")
    assert "a.txt: unsupported format" in str(err.value) and "b.stl: broken link" in str(err.value)
    (d / "a.txt").unlink(), (d / "b.stl").unlink()
    with pytest.raises(ConfigError, match="yields no object: it is empty"):
        enumerate_objects(_src(d), 0, "/")


def test_object_id_collision_names_both_files(tmp_path):
    """#13: two names that sanitise to one id passed config check and failed snakemake -n."""
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box().export(d / "a b.obj")
    trimesh.creation.box().export(d / "a_b.obj")
    with pytest.raises(ConfigError, match="duplicate object id 'm-a_b'") as err:
        enumerate_objects(_src(d), 0, "/")
    assert str(d / "a b.obj") in str(err.value) and str(d / "a_b.obj") in str(err.value)
    (msg,) = source_problems(_src(d), 0, "/")
    assert "a b.obj" in msg and "a_b.obj" in msg


def test_config_check_reports_empty_sources_and_collisions(tmp_path):
    """`dexdata config check` (check_config) reports both before any job."""
    empty, clash = tmp_path / "empty", tmp_path / "clash"
    empty.mkdir(), clash.mkdir()
    (empty / "x.png").write_bytes(b"png")
    trimesh.creation.box().export(clash / "cup 1.obj")
    trimesh.creation.box().export(clash / "cup_1.stl")
    cfg = load_config()
    cfg["objects"]["sources"] = [{"type": "mesh_dir", "name": "e", "path": str(empty)},
                                 {"type": "mesh_dir", "name": "c", "path": str(clash)}]
    with pytest.raises(ConfigError) as err:
        check_config(cfg, base_dir=tmp_path)
    text = str(err.value)
    assert "objects.sources.0 (e: " in text and "x.png: unsupported format" in text
    assert "duplicate object id 'c-cup_1'" in text and "cup 1.obj" in text and "cup_1.stl" in text


def test_dexgraspnet_code_without_mesh_is_a_skipped_entry(tmp_path):
    for code in ("core-1", "core-2"):
        (tmp_path / code).mkdir()
    trimesh.creation.box().export(tmp_path / "core-1" / "model.obj")
    (tmp_path / "core-1" / "coacd").mkdir()
    trimesh.creation.box().export(tmp_path / "core-1" / "coacd" / "decomposed.obj")
    found = enumerate_sources({"sources": [{"type": "dexgraspnet", "name": "d", "path": str(tmp_path)}]}, 0, "/")
    assert [s.object_id for s in found.objects] == ["d-core-1"]
    assert [(e.object_id, e.reason.split(":")[0]) for e in found.skipped] == [("d-core-2", "no coacd/decomposed.obj")]


def test_two_procedural_sources_have_disjoint_seeds_and_forced_splits(tmp_path):
    cfg = {"sources": [{"type": "procedural", "name": "train", "count": 26, "split": "train"},
                       {"type": "procedural", "name": "test", "count": 13, "split": "test"},
                       {"type": "procedural", "name": "free", "count": 3}]}
    found = enumerate_sources(cfg, 0, tmp_path)
    by_source = {name: [s for s in found.objects if s.object_id.startswith(name + "-")]
                 for name in ("train", "test", "free")}
    assert [len(v) for v in by_source.values()] == [26, 13, 3]
    # the same families, other shapes: a source's seeds derive from its name
    assert {s.family for s in by_source["test"]} <= {s.family for s in by_source["train"]}
    assert not {s.seed for s in by_source["train"]} & {s.seed for s in by_source["test"]}
    assert found.forced_splits == {**{s.object_id: "train" for s in by_source["train"]},
                                   **{s.object_id: "test" for s in by_source["test"]}}
    # the split is not part of the object's description (prepare's spec): forcing it reruns no asset job
    assert all("split" not in s.as_dict() for s in found.objects)


def test_a_source_split_is_checked_by_the_config_schema(tmp_path):
    cfg = load_config()
    cfg["objects"]["sources"] = [{"type": "procedural", "name": "p", "count": 2, "split": "validation"}]
    with pytest.raises(ConfigError, match="validation"):
        check_config(cfg, base_dir=tmp_path)
