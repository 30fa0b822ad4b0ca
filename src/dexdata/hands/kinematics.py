"""Batched, differentiable forward kinematics of a :class:`~dexdata.hands.model.HandModel` (torch).

Shapes: B = batch, A = actuated joints (``actuated_names``), J = movable joints
(``joint_names``: every revolute/prismatic joint, actuated, mimic or locked, in topological order),
L = links (``link_names``: the root first, then each joint's child in joint order).

Everything runs on the device and dtype given to the constructor; gradients flow to the joint
values and to the root pose.

Floating base convention (matches :func:`dexdata.hands.sim_urdf.write_sim_urdf` with
``floating=True``): six joints, prismatic x, y, z (world axes) then revolute x, y, z, each about
the axis of the frame produced by the previous one (intrinsic x-y-z), i.e.
``R_world_root = Rx(a) @ Ry(b) @ Rz(c)``.
"""

from __future__ import annotations

import numpy as np
import torch

from dexdata.hands.model import HandModel, link_names, movable_joints, resolve_mimic
from dexdata.kernels.forward_kinematics import forward_kinematics, TreeConstants


def _skew(axis: torch.Tensor) -> torch.Tensor:
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*axis.shape[:-1], 3, 3)


def axis_angle_rotation(axis: torch.Tensor, angle_rad: torch.Tensor) -> torch.Tensor:
    """Rodrigues rotation about a fixed unit ``axis`` (3,) by ``angle_rad`` (B,) -> (B, 3, 3)."""
    k = _skew(axis)
    kk = k @ k
    eye = torch.eye(3, dtype=angle_rad.dtype, device=angle_rad.device)
    s = torch.sin(angle_rad)[:, None, None]
    c = torch.cos(angle_rad)[:, None, None]
    return eye + s * k + (1.0 - c) * kk


def _rot_x(a: torch.Tensor) -> torch.Tensor:
    one, zero = torch.ones_like(a), torch.zeros_like(a)
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([one, zero, zero, zero, c, -s, zero, s, c], -1).reshape(*a.shape, 3, 3)


def _rot_y(a: torch.Tensor) -> torch.Tensor:
    one, zero = torch.ones_like(a), torch.zeros_like(a)
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([c, zero, s, zero, one, zero, -s, zero, c], -1).reshape(*a.shape, 3, 3)


def _rot_z(a: torch.Tensor) -> torch.Tensor:
    one, zero = torch.ones_like(a), torch.zeros_like(a)
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], -1).reshape(*a.shape, 3, 3)


def floating_root_values(root_pos_world: torch.Tensor, root_rot_world: torch.Tensor) -> torch.Tensor:
    """Root pose -> the six floating-base joint values (B, 6): x, y, z [m], a, b, c [rad].

    ``root_rot_world = Rx(a) @ Ry(b) @ Rz(c)``; b in [-pi/2, pi/2], a and c in (-pi, pi].
    Inputs: (B, 3) and (B, 3, 3).
    """
    r = root_rot_world
    b = torch.atan2(r[:, 0, 2], torch.sqrt(r[:, 0, 0] ** 2 + r[:, 0, 1] ** 2))
    a = torch.atan2(-r[:, 1, 2], r[:, 2, 2])
    c = torch.atan2(-r[:, 0, 1], r[:, 0, 0])
    return torch.cat([root_pos_world, torch.stack([a, b, c], dim=-1)], dim=-1)


def floating_root_pose(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`floating_root_values`: (B, 6) -> root_pos_world (B, 3), root_rot_world (B, 3, 3)."""
    rot = _rot_x(values[:, 3]) @ _rot_y(values[:, 4]) @ _rot_z(values[:, 5])
    return values[:, :3], rot


class _Permute(torch.autograd.Function):
    """``x[:, perm]`` for a permutation, with the inverse permutation as its backward (a plain
    gather instead of the scatter-add that indexing's backward needs)."""
    @staticmethod
    def forward(ctx, x, perm, inverse):
        ctx.save_for_backward(inverse)
        return x.index_select(1, perm)

    @staticmethod
    def backward(ctx, grad):
        (inverse,) = ctx.saved_tensors
        return grad.index_select(1, inverse), None, None


class HandKinematics:
    """Forward kinematics of a fixed-topology hand, batched over configurations.

    Args:
        model: the hand (``actuated``/``locked``/mimic relations already configured).
        device: torch device for every tensor this object makes.
        dtype: torch.float32 or torch.float64.
    """
    # float32 FK runs as one warp kernel per pose (dexdata.kernels.forward_kinematics); False: torch
    use_kernel: bool = True

    def __init__(self, model: HandModel, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32):
        self.model = model
        self.device = torch.device(device)
        self.dtype = dtype
        self.link_names: list[str] = link_names(model)
        self.actuated_names: list[str] = list(model.actuated)
        movable = movable_joints(model)
        self.joint_names: list[str] = [j.name for j in movable]
        act_index = {n: i for i, n in enumerate(self.actuated_names)}
        src, mult, off = [], [], []
        for j in movable:
            if j.name in model.locked:
                src.append(0)
                mult.append(0.0)
                off.append(float(model.locked[j.name]))
            else:
                s, m, o = resolve_mimic(model, j.name)
                src.append(act_index[s])
                mult.append(m)
                off.append(o)
        kw = dict(device=self.device, dtype=dtype)
        self._src = torch.tensor(src, device=self.device, dtype=torch.long)
        self._mult = torch.tensor(mult, **kw)
        self._off = torch.tensor(off, **kw)
        joint_col = {n: i for i, n in enumerate(self.joint_names)}
        link_index = {n: i for i, n in enumerate(self.link_names)}
        # per-joint constants, stacked over every joint (fixed ones too) in description order:
        # joint k moves link k + 1 (``link_names`` is the root, then each joint's child)
        kinds = [j.kind for j in model.joints]
        origins = torch.as_tensor(np.array([j.origin_parent for j in model.joints]).reshape(-1, 4, 4), **kw)
        axes = torch.as_tensor(np.array([j.axis_child for j in model.joints]).reshape(-1, 3), **kw)
        revolute = torch.tensor([k == "revolute" for k in kinds], **kw)
        prismatic = torch.tensor([k == "prismatic" for k in kinds], **kw)
        self._r0 = origins[:, :3, :3].contiguous()  # (K, 3, 3) joint frame in the parent link
        self._p0 = origins[:, :3, 3].contiguous()  # (K, 3)
        k_axis = _skew(axes) * revolute[:, None, None]  # zero for non-revolute joints: no rotation
        self._k = k_axis
        self._kk = k_axis @ k_axis
        self._r0_axis = (self._r0 @ axes[:, :, None])[..., 0] * prismatic[:, None]  # (K, 3) slide direction
        self._col = torch.tensor([max(joint_col.get(j.name, -1), 0) for j in model.joints], device=self.device,
                                 dtype=torch.long)
        self._moving = torch.tensor([j.name in joint_col for j in model.joints], **kw)
        # the tree by depth: links of one depth are composed together (one batched product a level);
        # the per-joint constants are stored level by level, so a level's joints are one slice
        parent_link = [link_index[j.parent] for j in model.joints]
        depth = [0] * len(self.link_names)
        for k, par in enumerate(parent_link):
            depth[k + 1] = depth[par] + 1
        slot = {0: 0}  # link -> position within its depth level
        level_joints = []
        for d in range(1, max(depth, default=0) + 1):
            joints = [k for k in range(len(parent_link)) if depth[k + 1] == d]
            for pos_in_level, k in enumerate(joints):
                slot[k + 1] = pos_in_level
            level_joints.append(joints)
        # the same constants in description order for the one-kernel path (float32, warp)
        self._tree = None
        if dtype == torch.float32 and len(parent_link):

            self._tree = TreeConstants(self._r0, self._k, self._kk, self._p0, self._r0_axis, self._col, self._moving,
                                       parent_link, self.device)
        perm = torch.tensor([k for joints in level_joints for k in joints], device=self.device, dtype=torch.long)
        for name in ("_r0", "_p0", "_k", "_kk", "_r0_axis", "_col", "_moving"):
            setattr(self, name, getattr(self, name)[perm].contiguous())
        # per level: (slice of its joints, how to pick the parents from the previous level)
        self._levels = []
        start = 0
        for joints in level_joints:
            parents = [slot[parent_link[k]] for k in joints]
            n_prev = 1 if start == 0 else len(self._levels[-1][0])
            if len(set(parents)) == 1:
                pick = slice(parents[0], parents[0] + 1)  # one parent: broadcast
            elif parents == list(range(n_prev)):
                pick = slice(None)  # chains: the previous level in order
            else:
                pick = torch.tensor(parents, device=self.device, dtype=torch.long)
            self._levels.append((range(start, start + len(joints)), pick))
            start += len(joints)
        order = [0] + [k + 1 for joints in level_joints for k in joints]
        self._link_order = torch.tensor(np.argsort(order), device=self.device, dtype=torch.long)
        self._level_order = torch.tensor(order, device=self.device, dtype=torch.long)
        by_name = {j.name: j for j in model.joints}
        self._lower = torch.tensor([by_name[n].lower for n in self.actuated_names], **kw)
        self._upper = torch.tensor([by_name[n].upper for n in self.actuated_names], **kw)
        self._full_lower = torch.tensor([by_name[n].lower for n in self.joint_names], **kw)
        self._full_upper = torch.tensor([by_name[n].upper for n in self.joint_names], **kw)

    @property
    def num_actuated(self) -> int:
        return len(self.actuated_names)

    def joint_limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Lower and upper limits (A,) of the actuated joints [rad or m]."""
        return self._lower, self._upper

    def full_joint_limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Lower and upper limits (J,) of every movable joint, as written in the description."""
        return self._full_lower, self._full_upper

    def full_joint_values(self, q_actuated: torch.Tensor) -> torch.Tensor:
        """(B, A) actuated values -> (B, J) values of every movable joint (mimic + locked applied)."""
        if q_actuated.shape[-1] != self.num_actuated:
            raise ValueError(f"expected (B, {self.num_actuated}) actuated values, got {tuple(q_actuated.shape)}")
        if self.num_actuated == 0:
            return self._off.expand(q_actuated.shape[0], -1).clone()
        return q_actuated[:, self._src] * self._mult + self._off

    def forward(
        self,
        q_actuated: torch.Tensor,
        root_pos_world: torch.Tensor | None = None,
        root_rot_world: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Link positions (B, L, 3) [m] and rotations (B, L, 3, 3), in the world frame.

        ``q_actuated`` (B, A); ``root_pos_world`` (B, 3) and ``root_rot_world`` (B, 3, 3) give
        the root link's pose (identity when None).
        """
        q_full = self.full_joint_values(q_actuated)
        return self.forward_full(q_full, root_pos_world, root_rot_world)

    def forward_full(
        self,
        q_full: torch.Tensor,
        root_pos_world: torch.Tensor | None = None,
        root_rot_world: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """As :meth:`forward` from (B, J) values of every movable joint (no mimic applied)."""
        batch = q_full.shape[0]
        if root_rot_world is None:
            root_rot_world = torch.eye(3, dtype=q_full.dtype, device=q_full.device).expand(batch, 3, 3)
        if root_pos_world is None:
            root_pos_world = torch.zeros(batch, 3, dtype=q_full.dtype, device=q_full.device)
        root_rot_world = root_rot_world.expand(batch, 3, 3)
        root_pos_world = root_pos_world.expand(batch, 3)
        if not self._levels:
            return root_pos_world[:, None], root_rot_world[:, None]
        if self.use_kernel and self._tree is not None and q_full.dtype == torch.float32:

            return forward_kinematics(q_full, root_pos_world, root_rot_world, self._tree)
        # every joint's motion at once: R = R0 (I + sin q K + (1 - cos q) K^2), p = p0 + q R0 axis
        q = q_full[:, self._col] * self._moving  # (B, K); K and the slide are zero where they don't apply
        s = torch.sin(q)[..., None, None]
        c = torch.cos(q)[..., None, None]
        eye = torch.eye(3, dtype=q_full.dtype, device=q_full.device)
        r_local = torch.einsum("kij,bkjl->bkil", self._r0, eye + s * self._k + (1.0 - c) * self._kk)
        p_local = self._p0 + q[..., None] * self._r0_axis  # (B, K, 3)
        rots, poss = [root_rot_world[:, None]], [root_pos_world[:, None]]
        for joints, pick in self._levels:
            r_par, p_par = rots[-1][:, pick], poss[-1][:, pick]
            level = slice(joints.start, joints.stop)
            rots.append(r_par @ r_local[:, level])
            poss.append(p_par + (r_par @ p_local[:, level, :, None])[..., 0])
        pos = _Permute.apply(torch.cat(poss, dim=1), self._link_order, self._level_order)
        rot = _Permute.apply(torch.cat(rots, dim=1), self._link_order, self._level_order)
        return pos, rot

    def link_poses(
        self,
        q_actuated: torch.Tensor,
        root_pos_world: torch.Tensor | None = None,
        root_rot_world: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """(B, L, 4, 4) homogeneous link poses in the world frame, in ``link_names`` order."""
        pos, rot = self.forward(q_actuated, root_pos_world, root_rot_world)
        batch, n = pos.shape[:2]
        bottom = torch.zeros(batch, n, 1, 4, dtype=pos.dtype, device=pos.device)
        bottom[..., 0, 3] = 1.0
        return torch.cat([torch.cat([rot, pos[..., None]], dim=-1), bottom], dim=-2)

    def sample_actuated(self, batch: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(batch, A) actuated values uniform within their limits (generator on ``self.device``)."""
        u = torch.rand(batch, self.num_actuated, generator=generator, device=self.device, dtype=self.dtype)
        return self._lower + u * (self._upper - self._lower)
