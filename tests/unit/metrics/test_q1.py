"""Q1 on known contact sets."""

from __future__ import annotations

import numpy as np
import pytest

from dexdata.metrics.q1 import find_contacts, friction_cone_forces, q1_from_contacts

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)


def test_friction_cone_edges():
    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    f = friction_cone_forces(n, mu=0.5, edges=8)
    assert f.shape == (2, 8, 3)
    assert np.allclose(np.einsum("kej,kj->ke", f, n), 1.0)  # unit normal part
    tangential = f - n[:, None]
    assert np.allclose(np.linalg.norm(tangential, axis=2), 0.5)
    assert np.allclose(tangential.sum(axis=1), 0.0)


def test_antipodal_pairs_on_a_sphere_are_force_closure():
    r = 0.05
    points = AXES * r
    q = q1_from_contacts(points, -AXES)  # inward normals
    assert q > 0.1
    # flipping every normal mirrors the wrench set: same Q1
    assert q1_from_contacts(points, AXES) == pytest.approx(q)
    # a smaller friction coefficient can only lower Q1
    assert 0.0 < q1_from_contacts(points, -AXES, mu=0.2) < q


def test_contacts_on_one_side_are_not_force_closure():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(10, 3))
    d[:, 2] = np.abs(d[:, 2]) + 4.0  # a cap around the north pole (< ~25 deg from it)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # with mu = 1 (45 deg cones) no contact can push upwards: the object escapes along +z
    assert q1_from_contacts(0.05 * d, -d) == 0.0
    # a flat face pushed from one side
    face = np.c_[rng.uniform(-0.03, 0.03, size=(6, 2)), np.full(6, 0.05)]
    assert q1_from_contacts(face, np.tile([0.0, 0.0, -1.0], (6, 1))) == 0.0


def test_too_few_or_bad_contacts_give_zero():
    assert q1_from_contacts(np.zeros((0, 3)), np.zeros((0, 3))) == 0.0
    assert q1_from_contacts(np.array([[0.05, 0, 0]]), np.array([[-1.0, 0, 0]])) == 0.0
    assert q1_from_contacts(np.array([[0.05, 0, 0], [np.nan, 0, 0]]), -AXES[:2]) == 0.0
    # two antipodal contacts with friction: resist forces but no torque about the axis -> 0
    assert q1_from_contacts(AXES[:2] * 0.05, -AXES[:2], mu=1.0) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="normals"):
        q1_from_contacts(np.zeros((2, 3)), np.zeros((3, 3)))


def test_torque_reference_point_matters():
    points = AXES * 0.05
    centred = q1_from_contacts(points, -AXES, center_m=np.zeros(3))
    shifted = q1_from_contacts(points + 1.0, -AXES, center_m=np.ones(3))
    assert shifted == pytest.approx(centred)
    assert q1_from_contacts(points, -AXES, center_m=np.array([0.2, 0, 0])) < centred


def test_find_contacts_takes_the_deepest_point_per_link():
    pts = np.arange(12, dtype=float).reshape(4, 3)
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    sd = np.array([[-0.02, -0.005, -0.001, -np.inf],   # contact at point 2
                   [-0.03, -0.02, -np.inf, -np.inf],   # no contact (> 1 cm)
                   [0.004, -0.002, -np.inf, -0.5]])    # penetrating point 0
    p, n, links = find_contacts(sd, pts, nrm, threshold_m=0.01)
    assert links.tolist() == [0, 2]
    assert np.allclose(p, pts[[2, 0]])
    assert np.allclose(n, -nrm[[2, 0]])
