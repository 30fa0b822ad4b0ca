"""The one-kernel forward kinematics (warp) against the torch level-by-level path, every registry hand."""

from __future__ import annotations

import pytest
import torch

from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.registry import HandSpec, builtin_hand_entries, load_hand


def _kin(name):
    return HandKinematics(load_hand(HandSpec.from_config(name, builtin_hand_entries()[name])), dtype=torch.float32)


@pytest.mark.parametrize("name", ["shadow", "inspire", "ability", "allegro", "leap"])
def test_kernel_fk_matches_torch_values_and_gradients(name):
    kin = _kin(name)
    assert kin._tree is not None
    g = torch.Generator().manual_seed(0)
    b = 64
    q = kin.sample_actuated(b, g).requires_grad_(True)
    pos = (torch.randn(b, 3, generator=g) * 0.1).requires_grad_(True)
    rot = torch.linalg.qr(torch.randn(b, 3, 3, generator=g))[0]
    rot = (rot * torch.sign(torch.linalg.det(rot))[:, None, None]).requires_grad_(True)
    n = len(kin.link_names)
    w_pos, w_rot = torch.randn(b, n, 3, generator=g), torch.randn(b, n, 3, 3, generator=g)
    out = {}
    for use in (False, True):
        kin.use_kernel = use
        lp, lr = kin.forward(q, pos, rot)
        loss = (lp * w_pos).sum() + (lr * w_rot).sum()
        out[use] = (lp, lr, *torch.autograd.grad(loss, [q, pos, rot]))
    kin.use_kernel = True
    for a, k in zip(out[False], out[True]):
        assert torch.allclose(a, k, atol=2e-5, rtol=1e-5)
    # only link positions asked for (no rotation gradient flowing back) works too
    lp, _ = kin.forward(q, pos, rot)
    (gq,) = torch.autograd.grad(lp.sum(), [q])
    assert torch.isfinite(gq).all()


def test_kernel_fk_root_only_gradient_and_identity_root():
    kin = _kin("inspire")
    q = torch.zeros(2, kin.num_actuated, requires_grad=True)
    lp, lr = kin.forward(q)
    assert torch.allclose(lr[:, 0], torch.eye(3).expand(2, 3, 3)) and torch.allclose(lp[:, 0], torch.zeros(2, 3))
    kin.use_kernel = False
    lp2, lr2 = kin.forward(q)
    assert torch.allclose(lp, lp2, atol=1e-6) and torch.allclose(lr, lr2, atol=1e-6)
