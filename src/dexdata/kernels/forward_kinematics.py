"""Forward kinematics of a hand's joint tree in one kernel per pose (forward and adjoint).

For joint k (description order; it moves link k + 1, its parent link ``parent[k]`` comes earlier):

    R_loc = R0_k (I + sin q K_k + (1 - cos q) K_k^2),    p_loc = p0_k + q a_k
    R[k + 1] = R[parent] R_loc,                           p[k + 1] = p[parent] + R[parent] p_loc

with q = q_full[col_k] * moving_k (0 for fixed joints), K_k the axis' skew matrix (zero unless
revolute) and a_k the slide direction (zero unless prismatic). One thread per pose walks the tree;
the adjoint walks it backwards with the link gradients in a scratch array, so no atomics are needed
and every run gives the same bits. Replaces one torch op per depth level (forward and backward, each
reading and writing B x L x 12 floats), the largest cost of a step at large batches.
"""

from __future__ import annotations

import torch
import warp as wp

from dexdata.kernels.meshes import warp_device_of, warp_stream_of

TERM = "forward_kinematics"

wp.set_module_options({"enable_backward": False})


@wp.func
def _local(r0: wp.mat33, kmat: wp.mat33, kk: wp.mat33, p0: wp.vec3, slide: wp.vec3, q: float):
    eye = wp.identity(n=3, dtype=float)
    rot = r0 @ (eye + wp.sin(q) * kmat + (1.0 - wp.cos(q)) * kk)
    return rot, p0 + q * slide


@wp.kernel
def fk_kernel(
    q_full: wp.array2d(dtype=float),
    root_pos: wp.array(dtype=wp.vec3),
    root_rot: wp.array(dtype=wp.mat33),
    r0: wp.array(dtype=wp.mat33),
    kmat: wp.array(dtype=wp.mat33),
    kk: wp.array(dtype=wp.mat33),
    p0: wp.array(dtype=wp.vec3),
    slide: wp.array(dtype=wp.vec3),
    col: wp.array(dtype=wp.int32),
    moving: wp.array(dtype=float),
    parent: wp.array(dtype=wp.int32),
    link_pos: wp.array2d(dtype=wp.vec3),
    link_rot: wp.array2d(dtype=wp.mat33),
):
    """One thread per pose b."""
    b = wp.tid()
    link_pos[b, 0] = root_pos[b]
    link_rot[b, 0] = root_rot[b]
    for k in range(r0.shape[0]):
        q = q_full[b, col[k]] * moving[k]
        rl, pl = _local(r0[k], kmat[k], kk[k], p0[k], slide[k], q)
        rp = link_rot[b, parent[k]]
        link_rot[b, k + 1] = rp @ rl
        link_pos[b, k + 1] = link_pos[b, parent[k]] + rp @ pl


@wp.kernel
def fk_backward_kernel(
    q_full: wp.array2d(dtype=float),
    r0: wp.array(dtype=wp.mat33),
    kmat: wp.array(dtype=wp.mat33),
    kk: wp.array(dtype=wp.mat33),
    p0: wp.array(dtype=wp.vec3),
    slide: wp.array(dtype=wp.vec3),
    col: wp.array(dtype=wp.int32),
    moving: wp.array(dtype=float),
    parent: wp.array(dtype=wp.int32),
    link_rot: wp.array2d(dtype=wp.mat33),
    grad_pos: wp.array2d(dtype=wp.vec3),
    grad_rot: wp.array2d(dtype=wp.mat33),
    grad_q: wp.array2d(dtype=float),
):
    """One thread per pose b; ``grad_pos``/``grad_rot`` hold dE/d(link pose) on entry and are
    accumulated into (each link's parent gets its children's share), ending with the root's."""
    b = wp.tid()
    n = r0.shape[0]
    for i in range(n):
        k = n - 1 - i
        q = q_full[b, col[k]] * moving[k]
        rl, pl = _local(r0[k], kmat[k], kk[k], p0[k], slide[k], q)
        par = parent[k]
        gr = grad_rot[b, k + 1]
        gp = grad_pos[b, k + 1]
        rp = link_rot[b, par]
        grad_rot[b, par] = grad_rot[b, par] + gr @ wp.transpose(rl) + wp.outer(gp, pl)
        grad_pos[b, par] = grad_pos[b, par] + gp
        g_rl = wp.transpose(rp) @ gr
        g_pl = wp.transpose(rp) @ gp
        d_rl = r0[k] @ (wp.cos(q) * kmat[k] + wp.sin(q) * kk[k])
        dq = wp.ddot(g_rl, d_rl) + wp.dot(g_pl, slide[k])
        grad_q[b, col[k]] = grad_q[b, col[k]] + dq * moving[k]


class TreeConstants:
    """Per-joint constants of a hand in description order, float32, on one device."""

    def __init__(self, r0, kmat, kk, p0, slide, col, moving, parent, device):
        dev = torch.device(device)
        f32 = dict(device=dev, dtype=torch.float32)
        self.r0 = torch.as_tensor(r0, **f32).contiguous()
        self.kmat = torch.as_tensor(kmat, **f32).contiguous()
        self.kk = torch.as_tensor(kk, **f32).contiguous()
        self.p0 = torch.as_tensor(p0, **f32).contiguous()
        self.slide = torch.as_tensor(slide, **f32).contiguous()
        self.col = torch.as_tensor(col, device=dev, dtype=torch.int32).contiguous()
        self.moving = torch.as_tensor(moving, **f32).contiguous()
        self.parent = torch.as_tensor(parent, device=dev, dtype=torch.int32).contiguous()
        if len(self.parent) and bool((self.parent.cpu() > torch.arange(len(self.parent))).any()):
            raise ValueError(f"{TERM}: joints must come after their parent link's joint")
        self.num_links = len(self.parent) + 1

    def _consts(self):
        return [wp.from_torch(self.r0, dtype=wp.mat33), wp.from_torch(self.kmat, dtype=wp.mat33),
                wp.from_torch(self.kk, dtype=wp.mat33), wp.from_torch(self.p0, dtype=wp.vec3),
                wp.from_torch(self.slide, dtype=wp.vec3), wp.from_torch(self.col), wp.from_torch(self.moving),
                wp.from_torch(self.parent)]


class _ForwardKinematics(torch.autograd.Function):
    @staticmethod
    def forward(ctx, q_full, root_pos, root_rot, tree: TreeConstants):
        q = q_full.detach().to(torch.float32).contiguous()
        rp = root_pos.detach().to(torch.float32).contiguous()
        rr = root_rot.detach().to(torch.float32).contiguous()
        batch = q.shape[0]
        pos = torch.empty(batch, tree.num_links, 3, dtype=torch.float32, device=q.device)
        rot = torch.empty(batch, tree.num_links, 3, 3, dtype=torch.float32, device=q.device)
        if batch:
            wdev = warp_device_of(q)  # initialises warp before any from_torch
            wp.launch(fk_kernel, dim=batch,
                      inputs=[wp.from_torch(q), wp.from_torch(rp, dtype=wp.vec3), wp.from_torch(rr, dtype=wp.mat33),
                              *tree._consts()],
                      outputs=[wp.from_torch(pos, dtype=wp.vec3), wp.from_torch(rot, dtype=wp.mat33)],
                      device=wdev, stream=warp_stream_of(q))
        ctx.tree = tree
        ctx.save_for_backward(q, rot)
        return pos, rot

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_pos, grad_rot):
        q, rot = ctx.saved_tensors
        tree = ctx.tree
        batch = q.shape[0]
        gp = torch.zeros(batch, tree.num_links, 3, dtype=torch.float32, device=q.device) if grad_pos is None \
            else grad_pos.to(torch.float32).contiguous().clone()
        gr = torch.zeros(batch, tree.num_links, 3, 3, dtype=torch.float32, device=q.device) if grad_rot is None \
            else grad_rot.to(torch.float32).contiguous().clone()
        gq = torch.zeros_like(q)
        if batch:
            wdev = warp_device_of(q)
            wp.launch(fk_backward_kernel, dim=batch,
                      inputs=[wp.from_torch(q), *tree._consts(), wp.from_torch(rot.detach(), dtype=wp.mat33)],
                      outputs=[wp.from_torch(gp, dtype=wp.vec3), wp.from_torch(gr, dtype=wp.mat33),
                               wp.from_torch(gq)],
                      device=wdev, stream=warp_stream_of(q))
        return gq, gp[:, 0], gr[:, 0], None


def forward_kinematics(q_full: torch.Tensor, root_pos_world: torch.Tensor, root_rot_world: torch.Tensor,
                       tree: TreeConstants) -> tuple[torch.Tensor, torch.Tensor]:
    """Link positions (B, L, 3) [m] and rotations (B, L, 3, 3) in the world frame, links in
    description order (the root first), from every movable joint's value (B, J) and the root pose
    (B, 3), (B, 3, 3); differentiable in all three."""
    if root_pos_world.shape != (q_full.shape[0], 3) or root_rot_world.shape != (q_full.shape[0], 3, 3):
        raise ValueError(f"{TERM}: root pose must be (B, 3) and (B, 3, 3) for B = {q_full.shape[0]}")
    return _ForwardKinematics.apply(q_full, root_pos_world, root_rot_world, tree)
