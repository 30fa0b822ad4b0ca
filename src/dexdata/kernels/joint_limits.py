"""E_j: joint-limit violation of the actuated joints.

Per grasp ``b``::

    E_j[b] = sum_a relu(q_ba - upper_a) + relu(lower_a - q_ba)

A warp kernel like the other energies (same host-wrapper shape, same device handling, one place
to look for every energy), although torch alone would be as fast: the term is tiny (B x A) and
one launch costs a few microseconds. Gradient: analytic from the forward kernel (+1 above the upper
limit, -1 below the lower, 0 inside), no ``wp.Tape``. Each thread owns one (b, a) entry, the
per-grasp sum uses ``wp.atomic_add`` only for violated joints.
"""

from __future__ import annotations

import torch
import warp as wp

from dexdata.kernels.meshes import check_finite, warp_device_of, warp_stream_of

TERM = "joint_limit_violation"

# gradients are analytic (computed in the forward kernel): no adjoint kernels to compile
wp.set_module_options({"enable_backward": False})


@wp.kernel
def joint_limit_kernel(
    q: wp.array2d(dtype=wp.float32),
    lower: wp.array(dtype=wp.float32),
    upper: wp.array(dtype=wp.float32),
    energy: wp.array(dtype=wp.float32),
    grad_out: wp.array2d(dtype=wp.float32),
):
    """One thread per (grasp b, joint a)."""
    b, a = wp.tid()
    v = q[b, a]
    g = float(0.0)
    if v > upper[a]:
        wp.atomic_add(energy, b, v - upper[a])
        g = 1.0
    elif v < lower[a]:
        wp.atomic_add(energy, b, lower[a] - v)
        g = -1.0
    grad_out[b, a] = g


def _launch(q, lower, upper):
    if q.ndim != 2:
        raise ValueError(f"{TERM}: q must have shape (B, A), got {tuple(q.shape)}")
    B, A = q.shape
    for name, t in (("lower", lower), ("upper", upper)):
        if t.ndim != 1 or t.shape[0] != A:
            raise ValueError(f"{TERM}: {name} must have shape (A,) = ({A},), got {tuple(t.shape)}")
        if t.device != q.device:
            raise ValueError(f"{TERM}: {name} is on {t.device}, q on {q.device}")
    check_finite("q", TERM, q)
    check_finite("lower", TERM, lower)
    check_finite("upper", TERM, upper)
    if A and bool((lower > upper).any()):
        raise ValueError(f"{TERM}: lower must be <= upper for every joint")
    dev = q.device
    qq = q.detach().to(torch.float32).contiguous()
    lo = lower.detach().to(torch.float32).contiguous()
    hi = upper.detach().to(torch.float32).contiguous()
    energy = torch.zeros(B, dtype=torch.float32, device=dev)
    grad = torch.empty(B, A, dtype=torch.float32, device=dev)
    if B and A:
        wdev = warp_device_of(qq)
        wp.launch(
            joint_limit_kernel, dim=(B, A),
            inputs=[wp.from_torch(qq), wp.from_torch(lo), wp.from_torch(hi)],
            outputs=[wp.from_torch(energy), wp.from_torch(grad)],
            device=wdev, stream=warp_stream_of(qq),
        )
    return energy, grad


class _JointLimitViolation(torch.autograd.Function):
    @staticmethod
    def forward(ctx, q, lower, upper):
        energy, grad = _launch(q, lower, upper)
        ctx.save_for_backward(grad)
        return energy

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_energy):
        (grad,) = ctx.saved_tensors
        return grad_energy[:, None] * grad, None, None


def joint_limit_violation(q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """E_j per grasp, differentiable w.r.t. ``q``.

    Args:
        q: (B, A) float32 actuated joint values [rad or m, as the joint].
        lower, upper: (A,) float32 joint limits, ``lower <= upper`` (constants).

    Returns:
        (B,) float32 summed violation.
    """
    return _JointLimitViolation.apply(q, lower, upper)
