"""Collision-sphere fitting and its metrics on simple link shapes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dexdata.hands.mesh_query import MeshQuery
from dexdata.hands.report import plot_hand_spheres, write_fit_report_md
from dexdata.hands.spheres import (
    REPORT_COLUMNS,
    SPHERE_COLUMNS,
    fit_hand_spheres,
    fit_link_spheres,
    sphere_fit_metrics,
    union_gap,
)

TOL_M = 0.003


def voxel_mesh(occ: np.ndarray, pitch_m: float) -> trimesh.Trimesh:
    """Watertight boundary of a boolean voxel grid (one quad per exposed voxel face)."""
    occ = np.asarray(occ, bool)
    pad = np.pad(occ, 1)
    tris = []
    for axis in range(3):
        a1, a2 = [a for a in range(3) if a != axis]
        for sgn in (-1, 1):
            exposed = pad & ~np.roll(pad, -sgn, axis=axis)
            for v in np.argwhere(exposed) - 1:
                base = v.astype(float)
                base[axis] += 1.0 if sgn > 0 else 0.0
                quad = np.repeat(base[None], 4, axis=0)
                quad[:, a1] += [0, 1, 1, 0]
                quad[:, a2] += [0, 0, 1, 1]
                if np.sign(np.cross(quad[1] - quad[0], quad[2] - quad[0])[axis]) != sgn:
                    quad = quad[::-1]
                tris += [quad[[0, 1, 2]], quad[[0, 2, 3]]]
    tri = np.asarray(tris) * pitch_m
    return trimesh.Trimesh(**trimesh.triangles.to_kwargs(tri), process=True)


def l_shape() -> trimesh.Trimesh:
    """A 2x2x5 cm bar with a 2x2x1 cm foot: the union of two boxes, as one watertight mesh."""
    occ = np.zeros((4, 2, 5), bool)
    occ[:2, :, :] = True
    occ[2:, :, 0] = True
    return voxel_mesh(occ, 0.01)


SHAPES = {
    "capsule": lambda: trimesh.creation.capsule(radius=0.01, height=0.04),
    "box": lambda: trimesh.creation.box((0.02, 0.02, 0.05)),
    "l_shape": l_shape,
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.01, height=0.04),
}


def test_l_shape_is_a_proper_solid():
    m = l_shape()
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(24e-6)


@pytest.mark.parametrize("name", list(SHAPES))
def test_fit_meets_targets_on_simple_links(name):
    mesh = SHAPES[name]()
    centers, radii = fit_link_spheres(mesh, 10, np.random.default_rng(0))
    assert centers.shape == (10, 3) and radii.shape == (10,)
    assert centers.dtype == np.float64 and np.all(radii > 0)
    met = sphere_fit_metrics(mesh, centers, radii, np.random.default_rng(1))
    assert met["coverage"] >= 0.95, met
    assert met["overshoot_p95_m"] <= 0.003, met
    # every centre inside the link
    assert np.all(MeshQuery(mesh).query(centers)[1])


def test_fit_is_deterministic():
    mesh = SHAPES["box"]()
    a = fit_link_spheres(mesh, 8, np.random.default_rng(5))
    b = fit_link_spheres(mesh, 8, np.random.default_rng(5))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_inscribed_only_has_no_overshoot():
    mesh = SHAPES["box"]()
    c, r = fit_link_spheres(mesh, 10, np.random.default_rng(0), max_inflate_m=0.0)
    met = sphere_fit_metrics(mesh, c, r, np.random.default_rng(1))
    assert met["overshoot_max_m"] <= 1e-5


def test_growth_up_to_max_spheres():
    mesh = trimesh.creation.box((0.02, 0.02, 0.08))
    c1, r1 = fit_link_spheres(mesh, 2, np.random.default_rng(0), max_inflate_m=0.0)
    c2, r2 = fit_link_spheres(mesh, 2, np.random.default_rng(0), max_spheres=30, max_inflate_m=0.0)
    assert len(r1) == 2 and 2 < len(r2) <= 30
    m1 = sphere_fit_metrics(mesh, c1, r1, np.random.default_rng(1))
    m2 = sphere_fit_metrics(mesh, c2, r2, np.random.default_rng(1))
    assert m2["coverage"] > m1["coverage"]


def test_non_watertight_mesh_still_fits():
    mesh = trimesh.creation.capsule(radius=0.008, height=0.03)
    keep = np.ones(len(mesh.faces), bool)
    keep[np.random.default_rng(0).choice(len(keep), 6, replace=False)] = False  # punch holes
    holed = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    assert not holed.is_watertight
    c, r = fit_link_spheres(holed, 10, np.random.default_rng(0))
    met = sphere_fit_metrics(mesh, c, r, np.random.default_rng(1))
    assert met["coverage"] >= 0.95 and met["overshoot_p95_m"] <= 0.003


def test_open_sheet_falls_back_to_convex_hull():
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    # two opposite faces only: no interior in the winding-number sense
    normals = box.face_normals
    sheet = trimesh.Trimesh(box.vertices, box.faces[np.abs(normals[:, 2]) > 0.5], process=False)
    q = MeshQuery(sheet)
    assert q.source == "convex_hull"
    c, r = fit_link_spheres(sheet, 4, np.random.default_rng(0))
    assert len(r) == 4


def test_metrics_exact_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.01)
    met = sphere_fit_metrics(mesh, np.zeros((1, 3)), np.array([0.01]), np.random.default_rng(0))
    assert met["coverage"] == 1.0
    # the icosphere is inscribed in the true sphere: only faceting error (< 0.1 mm)
    assert met["overshoot_p95_m"] < 1e-4 and met["overshoot_max_m"] < 1e-4


def test_metrics_oversized_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.01)
    met = sphere_fit_metrics(mesh, np.zeros((1, 3)), np.array([0.02]), np.random.default_rng(0))
    assert met["coverage"] == 1.0  # the link lies inside the ball
    assert met["overshoot_p95_m"] == pytest.approx(0.01, abs=2e-4)
    assert met["overshoot_max_m"] == pytest.approx(0.01, abs=2e-4)


def test_metrics_small_sphere_misses_coverage():
    mesh = trimesh.creation.box((0.02, 0.02, 0.05))
    met = sphere_fit_metrics(mesh, np.zeros((1, 3)), np.array([0.005]), np.random.default_rng(0))
    assert met["coverage"] == 0.0 and met["overshoot_max_m"] == 0.0
    met0 = sphere_fit_metrics(mesh, np.zeros((0, 3)), np.zeros(0), np.random.default_rng(0))
    assert met0["coverage"] == 0.0


def test_union_gap():
    p = np.array([[0.0, 0, 0], [0.03, 0, 0], [0.0, 0.015, 0]])
    g = union_gap(p, np.array([[0.0, 0, 0], [0.0, 0.02, 0]]), np.array([0.01, 0.002]))
    np.testing.assert_allclose(g, [0.0, 0.02, 0.003], atol=1e-12)


def test_fit_hand_spheres_tables(tmp_path):
    links = {
        "palm": trimesh.creation.box((0.03, 0.01, 0.03)),
        "finger": trimesh.creation.capsule(radius=0.008, height=0.03),
        "virtual": trimesh.Trimesh(),
    }
    spheres, report = fit_hand_spheres(links, {"palm": 6, "finger": 5, "virtual": 3},
                                       np.random.default_rng(0))
    assert list(spheres.columns) == SPHERE_COLUMNS and list(report.columns) == REPORT_COLUMNS
    assert set(spheres["link"]) == {"palm", "finger"}
    assert (spheres.groupby("link")["sphere_index"].max() + 1).to_dict() == {"palm": 6, "finger": 5}
    rep = report.set_index("link")
    assert rep.loc["virtual", "n_spheres"] == 0 and not rep.loc["virtual", "meets_target"]
    assert rep.loc["finger", "meets_target"]
    assert report["meets_target"].dtype == bool

    # report files
    png = plot_hand_spheres(links, spheres, tmp_path / "fit.png", "test hand")
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
    arr = (spheres[["center_x_m", "center_y_m", "center_z_m"]].to_numpy(),
           spheres["radius_m"].to_numpy(), spheres["link"].tolist())
    assert plot_hand_spheres(links, arr, tmp_path / "b" / "fit2.png", "tuple").stat().st_size > 0
    md = write_fit_report_md(report, tmp_path / "fit.md", "test hand").read_text()
    for name in links:
        assert f"| {name} |" in md
    assert "min coverage" in md and "virtual" in md.split("## Summary")[1]


def test_errors():
    mesh = SHAPES["box"]()
    with pytest.raises(ValueError):
        fit_link_spheres(mesh, 0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        fit_link_spheres(mesh, 5, np.random.default_rng(0), max_spheres=3)
    with pytest.raises(ValueError):
        fit_link_spheres(trimesh.Trimesh(), 5, np.random.default_rng(0))
    with pytest.raises(ValueError):
        fit_hand_spheres({"a": mesh}, {"b": 3}, np.random.default_rng(0))
