"""The mujoco backend's six-direction grasp test (:class:`dexdata.physics.mujoco.trials.MujocoGraspTest`)
on the Allegro fingertip grasp of test_sim_test.py: the engine-independent claims of the SAPIEN
``GraspSimulator`` tests (the protocol-level ones run for every backend there)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_sim_test import _rotated_root, grasp, sphere_parts, translation  # noqa: F401 (fixture)

pytest.importorskip("mujoco")

from dexdata.hands.folders import load_model_dir  # noqa: E402
from dexdata.hands.kinematics import HandKinematics  # noqa: E402
from dexdata.physics import SimTestParams  # noqa: E402
from dexdata.physics.mujoco.trials import MujocoGraspTest  # noqa: E402

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def simulator(grasp):
    return MujocoGraspTest(grasp[0], SimTestParams())


def test_good_grasp_holds_in_all_six_directions(grasp, simulator):
    _, q, center = grasp
    root = _rotated_root()
    res = simulator.test(root, q, root @ translation(center), sphere_parts())
    assert res.holds.tolist() == [True] * 6, res.translation_m
    assert np.all(res.translation_m < 0.02) and res.settle_translation_m < 0.01


def test_hand_far_from_the_object_fails_every_direction(grasp, simulator):
    _, q, center = grasp
    res = simulator.test(np.eye(4), q, translation(center + np.array([0.3, 0.0, 0.0])), sphere_parts())
    assert res.holds.tolist() == [False] * 6
    assert np.sum(res.translation_m > 4.0) >= 5 and res.settle_translation_m < 1e-6


def test_open_hand_next_to_the_object_does_not_hold_everywhere(grasp, simulator):
    model_dir, _, center = grasp
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    lo, hi = kin.joint_limits()
    q_open = torch.clamp(torch.zeros_like(lo), lo, hi).numpy()
    res = simulator.test(np.eye(4), q_open, translation(center + np.array([0.03, 0.0, 0.0])), sphere_parts())
    assert not res.success_all6


def test_bad_inputs_are_errors(grasp, simulator, tmp_path):
    _, q, center = grasp
    with pytest.raises(ValueError, match="no convex parts"):
        simulator.test(np.eye(4), q, translation(center), [])
    with pytest.raises(ValueError, match="expected 16 joint values"):
        simulator.test(np.eye(4), np.zeros(3), np.eye(4), sphere_parts())
    with pytest.raises(FileNotFoundError, match="sim.urdf"):
        MujocoGraspTest(tmp_path / "nope")


def test_self_collision_skips_parent_child_pairs_and_a_smaller_sphere_holds(grasp, simulator):
    """The test hand self-collides as SAPIEN's (URDF without SRDF: every pair but parent-child).
    MuJoCo's own parent filter skips the fixed base (welded to the world), so the builder excludes
    each parent-child pair; without that, the base's contacts with its children made the 2.5 cm
    sphere's grasp diverge (SAPIEN: holds in all six directions)."""
    _, q, center = grasp
    m, _ = simulator.compiled(sphere_parts(0.025))
    assert m.nexclude == len(simulator.hand.joints)
    res = simulator.test(np.eye(4), q, translation(center + np.array([0.0, 0.004, 0.0])), sphere_parts(0.025))
    assert res.holds.tolist() == [True] * 6, res.translation_m
