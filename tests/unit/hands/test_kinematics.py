"""Torch forward kinematics: mimic/locked handling, floating-root helpers, gradients, devices."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from dexdata.hands.kinematics import HandKinematics, floating_root_pose, floating_root_values
from dexdata.hands.model import joint_by_name, joint_motion, link_names
from dexdata.hands.registry import HandSpec, builtin_hand_entries, load_hand


def hand(name: str, **overrides):
    return load_hand(HandSpec.from_config(name, dict(builtin_hand_entries()[name], **overrides)))


def numpy_fk(model, q_full: dict[str, float]) -> dict[str, np.ndarray]:
    """Reference FK in numpy (4x4 products), independent of the torch code path."""
    poses = {model.root_link: np.eye(4)}
    for j in model.joints:
        value = model.locked.get(j.name, q_full.get(j.name, 0.0))
        poses[j.child] = poses[j.parent] @ j.origin_parent @ joint_motion(j, value)
    return poses


def test_full_joint_values_inspire_mimic_chain():
    model = hand("inspire")
    kin = HandKinematics(model, dtype=torch.float64)
    assert kin.actuated_names == builtin_hand_entries()["inspire"]["actuated"]
    assert len(kin.joint_names) == 12 and kin.link_names == link_names(model)
    q = kin.sample_actuated(5, torch.Generator().manual_seed(0))
    full = kin.full_joint_values(q)
    col = {n: i for i, n in enumerate(kin.joint_names)}
    pitch = q[:, kin.actuated_names.index("right_hand_thumb_CMC_pitch_joint")]
    mcp = 1.3333333333333335 * pitch - 0.08144869842640205
    torch.testing.assert_close(full[:, col["right_hand_thumb_MCP_joint"]], mcp)
    torch.testing.assert_close(full[:, col["right_hand_thumb_IP_joint"]], 0.5 * mcp)
    for n in kin.actuated_names:
        torch.testing.assert_close(full[:, col[n]], q[:, kin.actuated_names.index(n)])


@pytest.mark.parametrize("name", ["ability", "shadow"])
def test_matches_numpy_reference(name):
    model = hand(name)
    kin = HandKinematics(model, dtype=torch.float64)
    q = kin.sample_actuated(4, torch.Generator().manual_seed(1))
    poses = kin.link_poses(q)
    full = kin.full_joint_values(q)
    for b in range(q.shape[0]):
        ref = numpy_fk(model, dict(zip(kin.joint_names, full[b].tolist())))
        for i, ln in enumerate(kin.link_names):
            np.testing.assert_allclose(poses[b, i].numpy(), ref[ln], atol=1e-12)


def test_locked_joints_and_limits():
    model = hand("shadow", root_link="rh_forearm", locked={"rh_WRJ1": 0.2, "rh_WRJ2": -0.3})
    kin = HandKinematics(model, dtype=torch.float64)
    assert kin.num_actuated == 22 and len(kin.joint_names) == 24
    q = kin.sample_actuated(3, torch.Generator().manual_seed(2))
    full = kin.full_joint_values(q)
    assert torch.all(full[:, kin.joint_names.index("rh_WRJ1")] == 0.2)
    assert torch.all(full[:, kin.joint_names.index("rh_WRJ2")] == -0.3)
    ref = numpy_fk(model, dict(zip(kin.joint_names, full[0].tolist())))
    pos, _ = kin.forward(q[:1])
    np.testing.assert_allclose(pos[0, kin.link_names.index("rh_thdistal")].numpy(), ref["rh_thdistal"][:3, 3], atol=1e-12)
    lower, upper = kin.joint_limits()
    assert lower.shape == (22,) and torch.all(lower <= upper)
    j = joint_by_name(model)["rh_FFJ4"]
    i = kin.actuated_names.index("rh_FFJ4")
    assert (lower[i].item(), upper[i].item()) == (j.lower, j.upper)
    assert torch.all((q >= lower) & (q <= upper))


def test_floating_root_values_roundtrip():
    rot = torch.as_tensor(Rotation.random(200, random_state=3).as_matrix())
    pos = torch.randn(200, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    values = floating_root_values(pos, rot)
    assert values.shape == (200, 6)
    p2, r2 = floating_root_pose(values)
    torch.testing.assert_close(p2, pos)
    torch.testing.assert_close(r2, rot, atol=1e-12, rtol=0)
    # convention: intrinsic x-y-z == scipy's "XYZ"
    ref = Rotation.from_matrix(rot.numpy()).as_euler("XYZ")
    np.testing.assert_allclose(values[:, 3:].numpy(), ref, atol=1e-9)


def test_root_pose_applied():
    kin = HandKinematics(hand("allegro"), dtype=torch.float64)
    q = kin.sample_actuated(6, torch.Generator().manual_seed(4))
    rot = torch.as_tensor(Rotation.random(6, random_state=4).as_matrix())
    pos = torch.randn(6, 3, dtype=torch.float64)
    local = kin.link_poses(q)
    world = kin.link_poses(q, pos, rot)
    root = torch.eye(4, dtype=torch.float64).repeat(6, 1, 1)
    root[:, :3, :3], root[:, :3, 3] = rot, pos
    torch.testing.assert_close(world, root[:, None] @ local)


def test_gradcheck_float64():
    kin = HandKinematics(hand("inspire"), dtype=torch.float64)
    q = kin.sample_actuated(2, torch.Generator().manual_seed(5)).requires_grad_(True)
    pos = torch.randn(2, 3, dtype=torch.float64, requires_grad=True)
    rot = torch.as_tensor(Rotation.random(2, random_state=5).as_matrix()).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b, c: kin.link_poses(a, b, c), (q, pos, rot), eps=1e-6, atol=1e-6)
    values = torch.randn(2, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda v: floating_root_pose(v)[1], (values,))


def test_gradients_reach_all_actuated():
    kin = HandKinematics(hand("leap"), dtype=torch.float32)
    q = kin.sample_actuated(3, torch.Generator().manual_seed(6)).requires_grad_(True)
    pos = torch.zeros(3, 3, requires_grad=True)
    p, r = kin.forward(q, pos, None)
    (p.sum() + (r * torch.arange(9.0).reshape(3, 3)).sum()).backward()  # a distal joint only turns its link
    assert torch.all(q.grad.abs().sum(0) > 0)
    torch.testing.assert_close(pos.grad, torch.full((3, 3), float(len(kin.link_names))))


def test_float32_agrees_with_float64():
    model = hand("shadow")
    k64 = HandKinematics(model, dtype=torch.float64)
    k32 = HandKinematics(model, dtype=torch.float32)
    q = k64.sample_actuated(64, torch.Generator().manual_seed(7))
    p64, _ = k64.forward(q)
    p32, _ = k32.forward(q.float())
    assert (p64 - p32.double()).abs().max() < 1e-6


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    model = hand("allegro")
    cpu = HandKinematics(model, device="cpu", dtype=torch.float64)
    gpu = HandKinematics(model, device="cuda", dtype=torch.float64)
    q = cpu.sample_actuated(128, torch.Generator().manual_seed(8))
    qg = q.cuda().requires_grad_(True)
    p_gpu, _ = gpu.forward(qg)
    p_gpu.sum().backward()
    assert qg.grad is not None and qg.grad.device.type == "cuda"
    torch.testing.assert_close(p_gpu.cpu(), cpu.forward(q)[0])
    lower, _ = gpu.joint_limits()
    assert lower.device.type == "cuda"


def test_bad_shape():
    kin = HandKinematics(hand("ability"))
    with pytest.raises(ValueError, match=r"\(B, 6\)"):
        kin.full_joint_values(torch.zeros(2, 5))
