"""Palmar contact candidates."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import trimesh

from dexdata.hands.contacts import (
    CONTACT_COLUMNS,
    contact_candidates,
    contact_table,
    farthest_point_sampling,
)


def finger_box() -> trimesh.Trimesh:
    """A 1x1x4 cm box extending along +z from z = 0 (the joint), like a phalanx."""
    m = trimesh.creation.box((0.01, 0.01, 0.04))
    m.apply_translation((0.0, 0.0, 0.02))
    return m


def test_flex_axis_selects_the_leading_face():
    # flexing about +x through the origin moves a point at +z towards -y: v = x_hat x z_hat = -y
    pts, nrm = contact_candidates(finger_box(), np.array([1.0, 0, 0]), np.zeros(3),
                                  np.random.default_rng(0), n_points=16)
    assert pts.shape == (16, 3) and nrm.shape == (16, 3)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)
    assert np.all(nrm[:, 1] < -0.99)  # the -y (palmar) face only, none on the back (+y)
    np.testing.assert_allclose(pts[:, 1], -0.005, atol=1e-9)
    # the opposite axis flexes the other way
    _, nrm2 = contact_candidates(finger_box(), np.array([-1.0, 0, 0]), None,
                                 np.random.default_rng(0), n_points=8)
    assert np.all(nrm2[:, 1] > 0.99)


def test_fps_spreads_points():
    pts, _ = contact_candidates(finger_box(), np.array([1.0, 0, 0]), np.zeros(3),
                                np.random.default_rng(1), n_points=8)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 0.004  # 8 points on a 1x4 cm face are well apart
    assert np.ptp(pts[:, 2]) > 0.03  # and span the finger length


def test_deterministic():
    a = contact_candidates(finger_box(), np.array([1.0, 0, 0]), None, np.random.default_rng(3))
    b = contact_candidates(finger_box(), np.array([1.0, 0, 0]), None, np.random.default_rng(3))
    np.testing.assert_array_equal(a[0], b[0])


def test_palm_direction():
    pts, nrm = contact_candidates(trimesh.creation.box((0.05, 0.01, 0.05)), None, None,
                                  np.random.default_rng(0), n_points=10,
                                  palmar_dir_link=np.array([0, 0.0, 1.0]))
    assert len(pts) == 10 and np.all(nrm[:, 2] > 0.99)


def test_palmar_dir_flips_a_wrong_axis(caplog):
    with caplog.at_level(logging.WARNING):
        _, nrm = contact_candidates(finger_box(), np.array([-1.0, 0, 0]), None,
                                    np.random.default_rng(0), n_points=8,
                                    palmar_dir_link=np.array([0, -1.0, 0]))
    assert np.all(nrm[:, 1] < -0.99)
    assert "flipping" in caplog.text


def test_inverted_mesh_normals_are_fixed():
    m = finger_box()
    inv = trimesh.Trimesh(m.vertices, m.faces[:, ::-1], process=False)
    _, nrm = contact_candidates(inv, np.array([1.0, 0, 0]), None, np.random.default_rng(0), 8)
    assert np.all(nrm[:, 1] < -0.99)


def test_empty_results():
    # an impossible threshold
    pts, nrm = contact_candidates(finger_box(), np.array([1.0, 0, 0]), None,
                                  np.random.default_rng(0), min_cos=1.01)
    assert pts.shape == (0, 3) and nrm.shape == (0, 3)
    pts, _ = contact_candidates(trimesh.Trimesh(), np.array([1.0, 0, 0]), None,
                                np.random.default_rng(0))
    assert pts.shape == (0, 3)
    # a sphere rotating about an axis through its centre: v is tangent everywhere
    pts, _ = contact_candidates(trimesh.creation.icosphere(radius=0.01), np.array([0, 0, 1.0]),
                                np.zeros(3), np.random.default_rng(0), min_cos=0.2)
    assert len(pts) == 0


def test_errors():
    with pytest.raises(ValueError):
        contact_candidates(finger_box(), None, None, np.random.default_rng(0))
    with pytest.raises(ValueError):
        contact_candidates(finger_box(), np.zeros(3), None, np.random.default_rng(0))


def test_fps_helper():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [0.1, 0, 0], [0.9, 0, 0]])
    idx = farthest_point_sampling(p, 2, np.random.default_rng(0))
    assert abs(p[idx[0], 0] - p[idx[1], 0]) >= 0.8  # the second point is the farthest one
    assert len(farthest_point_sampling(p, 10, np.random.default_rng(0))) == 4


def test_contact_table():
    per = {
        "a": (np.zeros((2, 3)), np.tile([0, 0, 1.0], (2, 1))),
        "b": (np.zeros((0, 3)), np.zeros((0, 3))),
        "c": (np.ones((1, 3)), np.array([[1.0, 0, 0]])),
    }
    t = contact_table(per)
    assert list(t.columns) == CONTACT_COLUMNS
    assert t["link"].tolist() == ["a", "a", "c"] and t["point_index"].tolist() == [0, 1, 0]
    assert list(contact_table({}).columns) == CONTACT_COLUMNS
