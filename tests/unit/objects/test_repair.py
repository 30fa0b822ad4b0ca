"""Loading, repair, remesh, normalisation and mass properties of object meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dexdata.objects.procedural import generate
from dexdata.objects.repair import load_mesh, mass_properties, normalise_mesh, repair_mesh
from dexdata.errors import AssetError

PITCH = 0.05


def _box(extents=(1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


def _fine_box(levels: int = 4) -> trimesh.Trimesh:
    box = _box()
    v, f = box.vertices, box.faces
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    return trimesh.Trimesh(v, f)


def _plane_grid(n: int = 10, wavy: bool = False) -> trimesh.Trimesh:
    xx, yy = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    zz = 0.3 * np.sin(3 * xx) * np.cos(2 * yy) if wavy else np.zeros_like(xx)
    v = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])
    f = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            f += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return trimesh.Trimesh(v, np.array(f), process=False)


# ---------------------------------------------------------------------------------- repair


def test_clean_box_untouched():
    out, rep = repair_mesh(_box(), remesh_pitch=PITCH)
    assert rep["was_watertight"] and not rep["remeshed"] and not rep["filled_holes"]
    assert rep["volume"] == pytest.approx(1.0)
    expected = {
        "n_vertices_in", "n_faces_in", "merged_vertices", "removed_faces", "filled_holes",
        "was_watertight", "remeshed", "n_vertices_out", "n_faces_out", "volume",
    }  # fmt: skip
    assert expected <= set(rep)


def test_duplicate_vertices_merged():
    box = _box()
    soup = trimesh.Trimesh(box.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3), process=False)
    out, rep = repair_mesh(soup, remesh_pitch=PITCH)
    assert rep["merged_vertices"] == 36 - 8
    assert out.is_watertight and not rep["remeshed"]
    assert rep["n_vertices_out"] == 8


def test_degenerate_and_duplicate_faces_dropped():
    box = _box()
    faces = np.vstack([box.faces, [[0, 0, 1]], box.faces[:1], box.faces[1:2, ::-1]])
    out, rep = repair_mesh(trimesh.Trimesh(box.vertices, faces, process=False), remesh_pitch=PITCH)
    assert rep["removed_faces"] == 3
    assert len(out.faces) == 12 and out.is_watertight and not rep["remeshed"]


def test_flipped_winding_fixed():
    box = _box()
    flipped = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    assert flipped.volume < 0
    out, rep = repair_mesh(flipped, remesh_pitch=PITCH)
    assert out.volume == pytest.approx(1.0) and not rep["remeshed"]
    # a partially flipped mesh too
    faces = box.faces.copy()
    faces[:4] = faces[:4, ::-1]
    out, rep = repair_mesh(trimesh.Trimesh(box.vertices, faces, process=False), remesh_pitch=PITCH)
    assert out.is_winding_consistent and out.volume == pytest.approx(1.0)
    assert rep["faces_flipped"] == 4  # recorded: how many faces were turned


def _sliver_box() -> trimesh.Trimesh:
    """A watertight box (50 faces) with one zero-area face: the edge a-b of one face is split at
    its midpoint c on that side only, and the sliver a-b-c closes the surface."""
    box = trimesh.creation.box((1.0, 0.8, 0.6)).subdivide()
    v, f = np.array(box.vertices), [list(x) for x in box.faces]
    a, b, d = f[0]
    c = len(v)
    v = np.vstack([v, 0.5 * (v[a] + v[b])])
    f[0] = [a, c, d]
    f += [[c, b, d], [a, b, c]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def test_zero_area_face_is_collapsed_not_remeshed():
    """#13: dropping the sliver opened the box and voxel-remeshed it (50 -> ~39,000 faces)."""
    mesh = _sliver_box()
    assert mesh.is_watertight and (~mesh.nondegenerate_faces()).sum() == 1
    out, rep = repair_mesh(mesh, remesh_pitch=PITCH)
    assert rep["degenerate_faces_collapsed"] == 1 and rep["remeshed"] is False
    assert rep["remesh_reason"] == "" and not rep["filled_holes"]
    assert out.is_watertight and len(out.faces) == 50  # the neighbour is split: one face in, one out
    assert out.nondegenerate_faces().all() and out.volume == pytest.approx(0.48)


def test_near_coincident_corners_are_merged_not_remeshed():
    box = _fine_box(2)
    v = np.array(box.vertices)
    i, j = box.edges_unique[0]
    v[j] = v[i] + 1e-10 * (v[j] - v[i])  # a zero-length edge: its two faces have no area
    out, rep = repair_mesh(trimesh.Trimesh(v, box.faces, process=False), remesh_pitch=PITCH)
    assert rep["remeshed"] is False and rep["degenerate_faces_collapsed"] >= 1
    assert out.is_watertight and len(out.faces) == len(box.faces) - 2


def _fin_box() -> trimesh.Trimesh:
    """A closed unit box with a one-sided square fin (two triangles) standing on one top edge."""
    box = _box()
    v, f = np.array(box.vertices), np.array(box.faces)
    ia = int(np.flatnonzero(np.all(np.isclose(v, [-0.5, -0.5, 0.5]), axis=1))[0])
    ib = int(np.flatnonzero(np.all(np.isclose(v, [0.5, -0.5, 0.5]), axis=1))[0])
    n = len(v)
    v = np.vstack([v, [[-0.5, -0.5, 1.3], [0.5, -0.5, 1.3]]])
    return trimesh.Trimesh(v, np.vstack([f, [[ia, ib, n + 1], [ia, n + 1, n]]]), process=False)


def test_non_manifold_fin_is_dropped_not_turned_into_a_slab():
    """#13: the fin was voxel-remeshed into a solid slab (14 -> ~30,000 faces, volume +5%)."""
    out, rep = repair_mesh(_fin_box(), remesh_pitch=PITCH)
    assert rep["nonmanifold_edges"] == 1 and rep["nonmanifold_faces_dropped"] == 2
    assert rep["remeshed"] is False and rep["removed_faces"] == 2
    assert len(out.faces) == 12 and out.is_watertight and out.volume == pytest.approx(1.0)


def test_non_manifold_open_surface_is_rejected_not_remeshed():
    fin = _fin_box()
    holed = trimesh.Trimesh(fin.vertices, fin.faces[2:], process=False)  # the box is open too
    with pytest.raises(AssetError, match="non-manifold") as err:
        repair_mesh(holed, path="fin.obj", remesh_pitch=PITCH)
    assert err.value.path == "fin.obj" and "not remeshed" in err.value.reason
    # an open shell with a small closed part touching it along an edge: the shell is the object
    s = trimesh.creation.icosphere(3)
    half = trimesh.Trimesh(s.vertices, s.faces[s.triangles_center[:, 2] < 0.1])
    edge = half.vertices[half.edges_unique[0]]
    tip = edge.mean(axis=0) + [0.0, 0.0, -0.05]
    tet = trimesh.Trimesh(np.vstack([edge, tip, tip + [0.03, 0.03, 0.0]]), [[0, 1, 2], [1, 0, 3], [0, 2, 3], [1, 3, 2]])
    tet.fix_normals()
    with pytest.raises(AssetError, match="non-manifold"):
        repair_mesh(trimesh.util.concatenate([half, tet]), remesh_pitch=PITCH)


def test_two_disjoint_bodies_rejected_unless_allowed():
    a, b = _box(), _box()
    b.apply_translation([2.0, 0.0, 0.0])  # a gap of one box width
    pair = trimesh.util.concatenate([a, b])
    with pytest.raises(AssetError, match="several bodies: the mesh holds 2 separate bodies") as err:
        repair_mesh(pair, path="pair.obj", remesh_pitch=PITCH, allow_multiple_bodies=False)
    assert err.value.stage == "repair" and err.value.path == "pair.obj"
    out, rep = repair_mesh(pair, remesh_pitch=PITCH, allow_multiple_bodies=True)
    assert rep["num_bodies"] == 2 and not rep["remeshed"] and out.volume == pytest.approx(2.0)
    # overlapping or nested parts are one body (a union of parts, e.g. a DexGraspNet decomposition)
    c = _box((0.5, 0.5, 0.5))
    c.apply_translation([0.25, 0.25, 0.25])
    _, rep = repair_mesh(trimesh.util.concatenate([_box(), c]), remesh_pitch=PITCH, allow_multiple_bodies=False)
    assert rep["num_bodies"] == 1


def test_missing_face_hole_filled():
    box = _box()
    holed = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)  # one square side gone
    assert not holed.is_watertight
    out, rep = repair_mesh(holed, remesh_pitch=PITCH)
    assert rep["filled_holes"] and not rep["remeshed"]
    assert out.is_watertight and out.volume == pytest.approx(1.0)


def test_non_manifold_edge_repaired_locally_not_remeshed():
    a = _box()
    b = _box()
    b.apply_translation([1.0, 1.0, 0.0])  # shares one edge with a: 4 faces on that edge
    out, rep = repair_mesh(trimesh.util.concatenate([a, b]), remesh_pitch=PITCH)
    # the two closed boxes get their own vertices along the shared edge: exact, not voxelised
    assert rep["remeshed"] is False and rep["nonmanifold_edges"] == 1
    assert rep["nonmanifold_faces_dropped"] == 0 and rep["num_bodies"] == 1  # they touch: one body
    assert out.is_watertight and out.is_winding_consistent and len(out.faces) == 24
    assert rep["volume"] == pytest.approx(2.0)


def test_small_irregular_hole_goes_through_remesh():
    fine = _fine_box(4)
    centres = fine.triangles_center
    sel = np.argsort(np.linalg.norm(centres - [0.5, 0.03, 0.01], axis=1))[:7]
    holed = trimesh.Trimesh(fine.vertices, np.delete(fine.faces, sel, axis=0))
    out, rep = repair_mesh(holed, remesh_pitch=PITCH)
    assert rep["remeshed"] is True
    assert out.is_watertight and out.volume == pytest.approx(1.0, rel=0.08)


def test_remesh_deterministic():
    fine = _fine_box(4)
    holed = trimesh.Trimesh(fine.vertices, fine.faces[5:])
    a, _ = repair_mesh(holed, remesh_pitch=PITCH)
    b, _ = repair_mesh(holed, remesh_pitch=PITCH)
    assert a.vertices.tobytes() == b.vertices.tobytes()


def test_mug_with_hole_is_remeshed():
    mug = generate("mug", np.random.default_rng(0))
    holed = trimesh.Trimesh(mug.vertices, mug.faces[3:], process=False)
    out, rep = repair_mesh(holed, remesh_pitch=0.02)
    assert rep["remeshed"] and out.is_watertight and out.volume > 0


@pytest.mark.parametrize(
    "mesh",
    [
        pytest.param(_plane_grid(), id="plane"),
        pytest.param(_plane_grid(wavy=True), id="wavy-sheet"),
        pytest.param(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), id="triangle"),
    ],
)
def test_open_sheet_rejected(mesh):
    with pytest.raises(AssetError) as err:
        repair_mesh(mesh, path="sheet.obj", remesh_pitch=PITCH)
    assert err.value.stage == "repair" and err.value.path == "sheet.obj"


def test_half_sphere_and_big_hole_rejected_not_slab():
    s = trimesh.creation.icosphere(3)
    half = trimesh.Trimesh(s.vertices, s.faces[s.triangles_center[:, 2] < 0.1])
    with pytest.raises(AssetError, match="open mesh could not be made watertight"):
        repair_mesh(half, remesh_pitch=0.02)
    fine = _fine_box(3)
    sel = np.argsort(np.linalg.norm(fine.triangles_center - [0.5, 0, 0], axis=1))[:30]
    with pytest.raises(AssetError, match="open mesh"):
        repair_mesh(trimesh.Trimesh(fine.vertices, np.delete(fine.faces, sel, 0)), remesh_pitch=PITCH)


def test_double_sided_plane_rejected():
    g = _plane_grid()
    both = trimesh.Trimesh(g.vertices, np.vstack([g.faces, g.faces[:, ::-1]]), process=False)
    with pytest.raises(AssetError) as err:
        repair_mesh(both, remesh_pitch=PITCH)
    assert err.value.stage == "repair"


def test_no_remesh_option():
    fine = _fine_box(4)
    with pytest.raises(AssetError, match="remeshing is disabled"):
        repair_mesh(trimesh.Trimesh(fine.vertices, fine.faces[5:]), remesh_pitch=PITCH, allow_remesh=False)


# ---------------------------------------------------------------------------------- load


def test_load_errors(tmp_path):
    missing = tmp_path / "nope.obj"
    with pytest.raises(AssetError, match="does not exist") as err:
        load_mesh(missing)
    assert err.value.path == str(missing) and err.value.stage == "load"

    empty = tmp_path / "empty.obj"
    empty.write_text("")
    with pytest.raises(AssetError, match="empty"):
        load_mesh(empty)

    garbage = tmp_path / "garbage.obj"
    garbage.write_text("hello world\nthis is not a mesh\n")
    with pytest.raises(AssetError) as err:
        load_mesh(garbage)
    assert err.value.path == str(garbage) and err.value.stage == "load" and err.value.reason

    points = tmp_path / "points.obj"
    points.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(AssetError, match="no faces|not a mesh"):
        load_mesh(points)

    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    with pytest.raises(AssetError, match="NaN") as err:
        load_mesh(nan)
    assert str(nan) in str(err.value)

    bad_ext = tmp_path / "mesh.xyz"
    bad_ext.write_text("0 0 0\n")
    with pytest.raises(AssetError, match="unsupported extension"):
        load_mesh(bad_ext)

    garbage_stl = tmp_path / "garbage.stl"
    garbage_stl.write_bytes(b"\x00\x01not an stl at all")
    with pytest.raises(AssetError):
        load_mesh(garbage_stl)


def test_load_nan_in_ply(tmp_path):
    box = _box()
    v = box.vertices.copy()
    v[3, 1] = np.inf
    path = tmp_path / "inf.ply"
    trimesh.Trimesh(v, box.faces, process=False).export(path, encoding="ascii")
    with pytest.raises(AssetError, match="NaN or infinite"):
        load_mesh(path)


@pytest.mark.parametrize("ext", [".stl", ".ply", ".off", ".glb", ".obj"])
def test_load_round_trip(tmp_path, ext):
    mesh = generate("superquadric", np.random.default_rng(5))
    path = tmp_path / f"obj{ext}"
    mesh.export(path)
    loaded = load_mesh(path)
    assert loaded.is_watertight  # coincident vertices (STL soup) merged on load
    out, rep = repair_mesh(loaded, path=path, remesh_pitch=PITCH)
    assert not rep["remeshed"]
    assert out.volume == pytest.approx(mesh.volume, rel=1e-5)
    assert np.allclose(out.bounds, mesh.bounds, atol=1e-6)


def test_load_scene_transforms_applied(tmp_path):
    a = _box((1.0, 1.0, 1.0))
    b = _box((1.0, 1.0, 1.0))
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", geom_name="a")
    scene.add_geometry(b, node_name="b", geom_name="b", transform=trimesh.transformations.translation_matrix([3.0, 0, 0]))
    path = tmp_path / "scene.glb"
    scene.export(path)
    loaded = load_mesh(path)
    assert len(loaded.faces) == 24
    assert np.allclose(loaded.bounds, [[-0.5, -0.5, -0.5], [3.5, 0.5, 0.5]])


# ---------------------------------------------------------------------------------- normalise


@pytest.mark.parametrize("size", [10.0, 1e-3])
def test_normalise_scale_and_centre(size):
    box = _box((size, 0.5 * size, 0.25 * size))
    box.apply_translation([7.0 * size, -3.0, 2.0])
    out, info = normalise_mesh(box)
    radii = np.linalg.norm(out.vertices, axis=1)
    assert abs(radii.max() - 1.0) <= 1e-9
    assert np.allclose(out.bounds.mean(axis=0), 0.0, atol=1e-9)
    assert info["original_radius"] == pytest.approx(0.5 * size * np.sqrt(1 + 0.25 + 0.0625))
    back = out.vertices / info["scale"] - info["offset"]
    assert np.allclose(back, box.vertices, rtol=1e-9, atol=1e-9 * size)


def test_normalise_extent_limits():
    box = _box((10.0, 1.0, 1.0))
    with pytest.raises(AssetError, match="max_extent_m"):
        normalise_mesh(box, max_extent_m=2.0)
    with pytest.raises(AssetError, match="min_extent_m"):
        normalise_mesh(box, unit_m=1e-3, min_extent_m=0.02)
    normalise_mesh(box, unit_m=1e-2, min_extent_m=0.02, max_extent_m=2.0)


# ---------------------------------------------------------------------------------- mass


def test_mass_properties_box_scaling():
    box = _box((2.0, 1.0, 0.5))
    s, rho = 0.1, 500.0
    props = mass_properties(box, scale_m=s, density_kg_m3=rho)
    vol = 2.0 * 1.0 * 0.5 * s**3
    mass = rho * vol
    assert props["volume_m3"] == pytest.approx(vol)
    assert props["mass_kg"] == pytest.approx(mass)
    a, b, c = 2.0 * s, 1.0 * s, 0.5 * s
    expected = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    assert np.allclose(np.diag(props["inertia"]), expected)
    assert np.allclose(props["center_of_mass"], 0.0, atol=1e-12)
    assert np.allclose(props["principal_moments"], np.sort(expected))


def test_mass_properties_rejects_open_and_bad_args():
    box = _box()
    with pytest.raises(AssetError):
        mass_properties(trimesh.Trimesh(box.vertices, box.faces[2:]), 0.1, 500.0)
    with pytest.raises(ValueError):
        mass_properties(box, -1.0, 500.0)
