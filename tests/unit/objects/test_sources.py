import pytest

from dexdata.objects.sources import enumerate_objects, load_source_mesh
from dexdata.errors import AssetError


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
    with pytest.raises(ValueError, match="duplicate object id"):
        enumerate_objects(cfg, 0, tmp_path)
