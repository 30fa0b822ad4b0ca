"""E_j (joint_limit_violation) against numpy and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dexdata.kernels_setup import init_warp
from dexdata.kernels.joint_limits import joint_limit_violation

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA"))]


@pytest.fixture(scope="module", autouse=True)
def _warp():
    init_warp(None)


def _case(seed, B=8, A=22):
    rng = np.random.default_rng(seed)
    lower = rng.uniform(-1.0, 0.0, A).astype(np.float32)
    upper = (lower + rng.uniform(0.2, 1.5, A)).astype(np.float32)
    q = rng.uniform(-1.8, 1.8, (B, A)).astype(np.float32)
    return q, lower, upper


@pytest.mark.parametrize("device", DEVICES)
def test_matches_numpy_and_gradient(device):
    q, lo, hi = _case(0)
    # keep every joint 1e-3 away from its limits (the relu kinks)
    q = np.where(np.abs(q - hi) < 1e-3, q + 3e-3, q)
    q = np.where(np.abs(q - lo) < 1e-3, q - 3e-3, q)
    qt = torch.tensor(q, device=device, requires_grad=True)
    lt, ht = torch.tensor(lo, device=device), torch.tensor(hi, device=device)
    e = joint_limit_violation(qt, lt, ht)
    ref = (np.maximum(q - hi, 0) + np.maximum(lo - q, 0)).sum(axis=1)
    np.testing.assert_allclose(e.detach().cpu().numpy(), ref, rtol=1e-5, atol=1e-6)
    (e * torch.arange(1, 9, device=device)).sum().backward()
    eps = 1e-3  # joints are >= 2e-3 from their limits
    fd = np.zeros_like(q)
    for a in range(q.shape[1]):
        dq = torch.zeros_like(qt)
        dq[:, a] = eps
        ep = joint_limit_violation(qt.detach() + dq, lt, ht).cpu().numpy().astype(np.float64)
        em = joint_limit_violation(qt.detach() - dq, lt, ht).cpu().numpy().astype(np.float64)
        fd[:, a] = (ep - em) / (2 * eps) * np.arange(1, 9)
    np.testing.assert_allclose(qt.grad.cpu().numpy(), fd, rtol=1e-2, atol=1e-2)  # float32 sums of ~10
    np.testing.assert_array_equal(np.abs(qt.grad.cpu().numpy()) > 0, (q > hi) | (q < lo))


@pytest.mark.parametrize("device", DEVICES)
def test_inside_limits_zero(device):
    q, lo, hi = _case(1)
    inside = torch.tensor(np.clip(q, lo, hi), device=device, requires_grad=True)
    e = joint_limit_violation(inside, torch.tensor(lo, device=device), torch.tensor(hi, device=device))
    e.sum().backward()
    assert torch.all(e == 0) and torch.all(inside.grad == 0)


def test_bad_inputs():
    lo, hi = torch.zeros(3), torch.ones(3)
    with pytest.raises(ValueError, match="joint_limit_violation: q contains NaN"):
        joint_limit_violation(torch.full((2, 3), float("nan")), lo, hi)
    with pytest.raises(ValueError, match=r"\(A,\)"):
        joint_limit_violation(torch.zeros(2, 4), lo, hi)
    with pytest.raises(ValueError, match="lower must be <= upper"):
        joint_limit_violation(torch.zeros(2, 3), hi, lo)
