"""The SAPIEN six-direction success test, on a real allegro hand closed around a real sphere."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from dexdata.config import REPO_ROOT, load_config
from dexdata.hands.folders import load_model_dir
from dexdata.hands.stage import build_hand_model
from dexdata.hands.kinematics import HandKinematics
from dexdata.physics import GraspTestItem, SimParams, SimTestParams, get_backend
from dexdata.physics.sapien import GraspSimulator
from dexdata.physics.tasks import squeeze_targets

pytestmark = pytest.mark.physics
HAND = "allegro"
TIPS = ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip")
TIP_RADIUS_M = 0.013  # allegro fingertip meshes reach ~12 mm from their link origin; 1 mm clearance
SPHERE_RADIUS_M = 0.03


def build_hand(out_dir: Path, name: str = HAND) -> Path:
    build_hand_model(name, load_config()["hands"]["registry"][name], REPO_ROOT, out_dir)
    return out_dir


def fingertip_grasp(model_dir: Path, radius_m: float = SPHERE_RADIUS_M, steps: int = 800) -> tuple[np.ndarray, np.ndarray]:
    """A four-fingertip precision grasp of a sphere: (A,) joint values and the sphere centre (3,)
    in the hand root frame. Adam on the FK: every fingertip centre at radius + tip radius from the
    centre, every other link at least that far."""
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    idx = [kin.link_names.index(t) for t in TIPS]
    lo, hi = kin.joint_limits()
    q = ((lo + hi) / 2)[None].clone().requires_grad_(True)
    c = torch.tensor([[0.05, 0.0, 0.09]], dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([q, c], lr=0.01)
    mask = torch.ones(len(kin.link_names), dtype=torch.bool)
    mask[idx] = False
    for _ in range(steps):
        pos, _ = kin.forward(torch.minimum(torch.maximum(q, lo), hi))
        d_tips = (pos[0, idx] - c).norm(dim=-1)
        d_rest = (pos[0, mask] - c).norm(dim=-1)
        loss = ((d_tips - radius_m - TIP_RADIUS_M) ** 2).sum() + torch.relu(radius_m + TIP_RADIUS_M - d_rest).pow(2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    q_final = torch.minimum(torch.maximum(q, lo), hi).detach()
    pos, _ = kin.forward(q_final)
    err = ((pos[0, idx] - c).norm(dim=-1) - radius_m - TIP_RADIUS_M).abs().max().item()
    assert err < 1e-3, f"fingertip grasp did not converge ({err * 1e3:.2f} mm)"
    return q_final[0].numpy(), c[0].detach().numpy()


def sphere_parts(radius_m: float = SPHERE_RADIUS_M) -> list[np.ndarray]:
    return [np.asarray(trimesh.creation.icosphere(subdivisions=2, radius=radius_m).vertices)]


def translation(p) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p
    return t


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    model_dir = build_hand(tmp_path_factory.mktemp("hand") / "model")
    q, center = fingertip_grasp(model_dir)
    return model_dir, q, center


@pytest.fixture(scope="module")
def simulator(grasp):
    return GraspSimulator(grasp[0], SimTestParams())


def test_good_grasp_holds_in_all_six_directions(grasp, simulator):
    _, q, center = grasp
    # hand root somewhere in the world, rotated: the test must not depend on the frame
    root = np.eye(4)
    root[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    root[:3, 3] = [0.1, -0.2, 0.3]
    res = simulator.test(root, q, root @ translation(center), sphere_parts())
    assert res.holds.tolist() == [True] * 6, res.translation_m
    assert res.success_all6 and res.success_any
    assert np.all(res.translation_m < 0.02)
    assert res.settle_translation_m < 0.01


def _rotated_root() -> np.ndarray:
    root = np.eye(4)
    root[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    root[:3, 3] = [0.1, -0.2, 0.3]
    return root


def _same(a, b) -> bool:
    """Field-for-field identical results (but the wall time)."""
    return (np.array_equal(a.holds, b.holds) and np.array_equal(a.translation_m, b.translation_m)
            and a.settle_translation_m == b.settle_translation_m)


def test_backend_grasp_tests_keep_the_items_order(grasp, backend, skip_unbuilt):
    """The protocol's grasp test: one result per item, in order."""
    skip_unbuilt(backend, "grasp_tests")
    model_dir, q, center = grasp
    root = _rotated_root()
    key = ("sphere", SPHERE_RADIUS_M)
    good = GraspTestItem(root, q, root @ translation(center), sphere_parts(), key)
    far = GraspTestItem(np.eye(4), q, translation(center + np.array([0.3, 0.0, 0.0])), sphere_parts(), key)
    physics = get_backend(backend)
    results = physics.grasp_tests(model_dir, [good, far], SimTestParams(), SimParams())
    assert [r.holds.tolist() for r in results] == [[True] * 6, [False] * 6]


def test_a_grasp_label_depends_on_that_grasp_only(grasp, backend, skip_unbuilt):
    """Issue #13: the same grasp gives the same result, field for field, alone, after other grasps
    (of another object, one that slips, one that holds), in reversed order and in another call
    (another shard). A scene reused across grasps fails this: PhysX keeps contact state that a
    teleport does not clear."""
    skip_unbuilt(backend, "grasp_tests")
    model_dir, q, center = grasp
    root = _rotated_root()
    small = ("sphere", 0.025)
    items = [
        GraspTestItem(root, q, root @ translation(center), sphere_parts(), ("sphere", SPHERE_RADIUS_M)),
        GraspTestItem(np.eye(4), q, translation(center + np.array([0.0, 0.004, 0.0])), sphere_parts(0.025), small),
        GraspTestItem(np.eye(4), q * 0.5, translation(center + np.array([0.01, 0.0, 0.0])), sphere_parts(), None),
        GraspTestItem(root, q, root @ translation(center + np.array([0.002, -0.003, 0.001])), sphere_parts(),
                      ("sphere", SPHERE_RADIUS_M)),
    ]
    physics = get_backend(backend)
    params, sim = SimTestParams(), SimParams()
    batch = physics.grasp_tests(model_dir, items, params, sim)
    reverse = physics.grasp_tests(model_dir, items[::-1], params, sim)[::-1]
    for i, item in enumerate(items):
        alone = physics.grasp_tests(model_dir, [item], params, sim)[0]
        assert _same(alone, batch[i]), (i, alone, batch[i])
        assert _same(alone, reverse[i]), (i, alone, reverse[i])


def test_hand_far_from_the_object_fails_every_direction(grasp, simulator):
    _, q, center = grasp
    obj = translation(center + np.array([0.3, 0.0, 0.0]))  # 30 cm away: nothing touches
    res = simulator.test(np.eye(4), q, obj, sphere_parts())
    assert res.holds.tolist() == [False] * 6
    assert not res.success_all6 and not res.success_any
    assert np.all(res.translation_m > 0.2)
    assert np.sum(res.translation_m > 4.0) >= 5  # free fall: 4.9 m in 1 s (towards the hand it hits the palm)
    assert res.settle_translation_m < 1e-6


def test_open_hand_next_to_the_object_does_not_hold_everywhere(grasp, simulator):
    """Fingers straight (closing direction blocked by nothing): the sphere rests against the
    fingertips' side at most, so it cannot hold against every direction."""
    model_dir, _, center = grasp
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    lo, hi = kin.joint_limits()
    q_open = torch.clamp(torch.zeros_like(lo), lo, hi).numpy()
    res = simulator.test(np.eye(4), q_open, translation(center + np.array([0.03, 0.0, 0.0])), sphere_parts())
    assert not res.success_all6


def test_an_object_without_parts_is_an_error(grasp, simulator):
    _, q, center = grasp
    with pytest.raises(ValueError, match="no convex parts"):
        simulator.test(np.eye(4), q, translation(center), [])


def test_squeeze_targets_close_and_respect_limits(grasp):
    model_dir, q, _ = grasp
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    params = SimTestParams(squeeze_rad=0.1)
    t = squeeze_targets(kin, q, params)
    from dexdata.hands.derived import closing_direction

    sign = closing_direction(kin).numpy()
    lo, hi = (x.numpy() for x in kin.joint_limits())
    assert np.all((t - q) * sign >= -1e-12)
    assert np.allclose(t[sign == 0], q[sign == 0])
    assert np.all(t >= lo - 1e-12) and np.all(t <= hi + 1e-12)
    at_limit = np.where(sign > 0, hi, lo)
    assert np.allclose(squeeze_targets(kin, at_limit, params)[sign != 0], at_limit[sign != 0])


def test_wrong_joint_count_is_an_error(grasp, simulator):
    with pytest.raises(ValueError, match="expected 16 joint values"):
        simulator.test(np.eye(4), np.zeros(3), np.eye(4), sphere_parts())


def test_missing_urdf_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        GraspSimulator(tmp_path / "nope")
