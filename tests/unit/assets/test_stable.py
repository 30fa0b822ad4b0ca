"""Stable resting poses: trimesh candidates, each checked in real SAPIEN physics."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.assets.stable import StableParams, candidate_poses, check_stable_poses, scale_candidates
from dexdata.physics import SimParams
from dexdata.physics.sapien.stable import settle

PARAMS, SIM = StableParams(), SimParams()


def _box():
    return trimesh.creation.box((0.08, 0.05, 0.03))


@pytest.mark.physics
def test_box_flat_is_stable_and_balanced_on_an_edge_falls():
    box = _box()
    parts = [box.vertices]
    flat = np.eye(4)
    flat[2, 3] = 0.015
    travel, turn = settle(parts, flat, PARAMS, SIM)
    assert travel < 1e-3 and turn < 0.5
    # balanced on its long edge, tilted 40 degrees off the unstable equilibrium: it tips over
    edge = np.eye(4)
    edge[:3, :3] = Rotation.from_euler("x", 40, degrees=True).as_matrix()
    edge[2, 3] = -trimesh.transform_points(box.vertices, edge)[:, 2].min()
    travel, turn = settle(parts, edge, PARAMS, SIM)
    assert turn > PARAMS.max_rotation_deg or travel > PARAMS.max_translation_m


def test_candidates_rest_on_the_table_most_probable_first():
    cands = candidate_poses(_box(), PARAMS)
    assert 1 <= len(cands) <= PARAMS.max_poses
    probs = [p for _, p in cands]
    assert probs == sorted(probs, reverse=True)
    for t, _ in cands:
        z = trimesh.transform_points(_box().vertices, t)[:, 2]
        assert abs(z.min()) < 1e-9  # touching the table top (z = 0)
        assert np.allclose(t[:2, 3], 0.0)


@pytest.mark.physics
def test_cone_checks_and_scaled_candidates_keep_their_poses(backend):
    cone = trimesh.creation.cone(radius=1.0, height=1.6, sections=32)
    unit = candidate_poses(cone, PARAMS)
    small = scale_candidates(unit, 0.05)
    checks = check_stable_poses(cone, [cone.vertices * 0.05], PARAMS, SIM, candidates=small, backend=backend)
    assert len(checks) == len(unit)
    # the base-down pose is the most probable, and it is stable
    assert checks[0].stable
    up = checks[0].transform_table[:3, :3] @ np.array([0, 0, 1.0])
    assert up[2] > 0.99
    for (t_unit, _), c in zip(unit, checks):
        assert np.allclose(c.transform_table[:3, :3], t_unit[:3, :3])
        assert np.allclose(c.transform_table[:3, 3], 0.05 * t_unit[:3, 3])


def test_sphere_has_no_candidate():
    assert candidate_poses(trimesh.creation.icosphere(3), PARAMS) == []
