"""Procedural object families: closed, outward, deterministic, fast."""

from __future__ import annotations

import time

import numpy as np
import pytest

from dexdata.objects.procedural import FAMILIES, generate, make_object, procedural_specs
from dexdata.seeding import derive_seed

REQUIRED = {
    "box", "cylinder", "sphere", "capsule", "cone", "torus", "bottle", "mug", "bowl",
    "l_shape", "t_shape", "convex_hull", "superquadric",
}  # fmt: skip


def test_required_families_present():
    assert REQUIRED <= set(FAMILIES)
    assert len(FAMILIES) >= 12


@pytest.mark.parametrize("family", FAMILIES)
def test_family_is_closed_volume(family):
    for s in range(8):
        mesh = generate(family, np.random.default_rng(s))
        assert mesh.is_watertight, (family, s)
        assert mesh.is_winding_consistent, (family, s)
        assert mesh.volume > 0, (family, s)
        assert np.isfinite(mesh.vertices).all()
        assert 500 <= len(mesh.faces) <= 5000, (family, len(mesh.faces))
        assert len(mesh.split(only_watertight=False)) == 1, (family, s)
        # positive signed volume + consistent winding = outward; no zero-area faces
        assert len(mesh.nondegenerate_faces()) == len(mesh.faces)


@pytest.mark.parametrize("family", FAMILIES)
def test_family_deterministic_and_seed_dependent(family):
    spec = {"object_id": f"proc-{family}-0000", "family": family, "seed": 1234}
    a = make_object(spec)
    b = make_object(dict(spec))
    assert a.vertices.tobytes() == b.vertices.tobytes()
    assert a.faces.tobytes() == b.faces.tobytes()
    c = make_object({**spec, "seed": 1235})
    assert a.vertices.shape != c.vertices.shape or a.vertices.tobytes() != c.vertices.tobytes()


def test_mug_has_handle_genus_one():
    mesh = generate("mug", np.random.default_rng(0))
    assert mesh.euler_number == 0  # one through-hole (the handle)
    # the handle sticks out on +x beyond the cup radius
    r_xy = np.linalg.norm(mesh.vertices[:, :2], axis=1)
    cup_r = np.median(r_xy[np.abs(mesh.vertices[:, 1]) > 0.5 * r_xy.max()])
    assert mesh.vertices[:, 0].max() > 1.3 * cup_r


def test_specs_deterministic_cycle():
    specs = procedural_specs(30, ["box", "mug", "torus"], seed=7)
    assert specs == procedural_specs(30, ["box", "mug", "torus"], seed=7)
    assert [s["family"] for s in specs[:4]] == ["box", "mug", "torus", "box"]
    assert specs[4]["object_id"] == "proc-mug-0004"
    assert specs[4]["seed"] == derive_seed(7, "procedural", 4)
    assert len({s["object_id"] for s in specs}) == 30
    assert procedural_specs(3, None, seed=1)[2]["family"] == FAMILIES[2]
    assert procedural_specs(0, None, seed=1) == []


def test_unknown_family_message():
    with pytest.raises(ValueError, match="teapot") as err:
        generate("teapot", np.random.default_rng(0))
    assert "box" in str(err.value) and "superquadric" in str(err.value)
    with pytest.raises(ValueError, match="teapot"):
        procedural_specs(3, ["box", "teapot"], seed=0)


def test_200_objects_fast():
    specs = procedural_specs(200, None, seed=0)
    t0 = time.perf_counter()
    meshes = [make_object(s) for s in specs]
    elapsed = time.perf_counter() - t0
    assert elapsed < 10.0  # average target < 50 ms; typical ~2 ms
    assert all(m.volume > 0 for m in meshes)


@pytest.mark.slow
def test_thousands_all_valid():
    for spec in procedural_specs(2000, None, seed=3):
        mesh = make_object(spec)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, spec
