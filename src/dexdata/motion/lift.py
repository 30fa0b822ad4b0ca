"""Lift demonstrations: a key pose (a seed grasp) -> a full trajectory of drive targets.

Three stages (Dex1B appendix, "Task-specific Trajectory Optimization"), ``num_frames`` frames at
``control_hz`` in all::

    frame 0 ............ reach_frames-1 | close | squeeze | lift ............ num_frames-1
    random start  ->  pre-grasp          -> key pose (key_frame) -> squeezed -> raised

* **pre-grasp**: the key pose backed off ``pregrasp_backoff_m`` against the approach direction
  (the palm's facing direction) with the fingers opened ``pregrasp_open_rad`` against the hand's
  closing direction; backed off further (up to 3 more times) while it still touches the object or
  the table.
* **start**: a random pose away from the object: ``start_distance_*_m`` from the pre-grasp, in a
  ``start_cone_deg`` cone around the backward approach direction tilted upwards, rotated by up to
  ``start_rotation_deg`` about a random axis, joints jittered around the opened ones; at least
  ``start_min_height_m`` above the table.
* **reach**: linear interpolation start -> pre-grasp (slerp for the rotation), then
  ``reach_iterations`` Adam steps on ``w_smooth * sum ||g_i - g_(i-1)||^2 + w_sdf * sum E_sdf(g_i)``
  over the inner frames (ends fixed); ``g`` = (root position m, 6D rotation, joints), E_sdf the
  sphere-mesh penetration of :mod:`dexdata.kernels.penetration` against the object and the table.
* **grasp**: ``close_frames`` from the pre-grasp to the key pose (``key_frame`` is the last of them),
  then ``squeeze_frames`` that move the joint targets ``squeeze_rad`` further along the closing
  direction (the over-shoot that makes the drives press).
* **lift**: the rest raise the root ``lift_height_m + lift_margin_m`` with a smooth-step profile,
  joint targets held at the squeezed ones (the margin covers the object sagging in the hand).

Rows of ``frames`` are the floating hand's drive targets: root x, y, z [m], root rx, ry, rz [rad,
intrinsic x-y-z, continuous in time: :func:`dexdata.motion.euler.continuous_euler_xyz`], then the
actuated joints [rad or m] in the hand's order. The root targets are in the trajectory's base
frame (``base_quat_wxyz_world``: the key pose's rotation, at the world origin; see
:func:`assemble`), where the key pose has root angles zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation, Slerp

from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz, matrix_to_rot6d, rot6d_to_matrix
from dexdata.kernels.meshes import MeshBank
from dexdata.kernels.penetration import sphere_penetration
from dexdata.motion.euler import continuous_euler_xyz
from dexdata.motion.euler import euler_xyz_matrix
from dexdata.params import from_config

ROOT_NAMES = ("root_x_m", "root_y_m", "root_z_m", "root_rx_rad", "root_ry_rad", "root_rz_rad")


@dataclass(frozen=True)
class LiftTrajectoryParams:
    num_frames: int = 64
    control_hz: float = 25.0
    reach_frames: int = 24
    close_frames: int = 12
    squeeze_frames: int = 4
    start_distance_lower_m: float = 0.15
    start_distance_upper_m: float = 0.25
    start_cone_deg: float = 45.0
    start_rotation_deg: float = 30.0
    start_joint_jitter: float = 0.1  # x joint range
    start_min_height_m: float = 0.05
    pregrasp_backoff_m: float = 0.06
    pregrasp_open_rad: float = 0.4
    pregrasp_open_m: float = 0.01
    squeeze_rad: float = 0.4
    squeeze_m: float = 0.005
    lift_height_m: float = 0.4
    lift_margin_m: float = 0.05
    reach_iterations: int = 100
    reach_lr: float = 0.003
    w_smooth: float = 1.0
    w_sdf: float = 100.0
    clear_tolerance_m: float = 0.001

    @classmethod
    def from_config(cls, cfg: dict) -> "LiftTrajectoryParams":
        p = from_config(cls, cfg)
        lift = p.num_frames - p.reach_frames - p.close_frames - p.squeeze_frames
        if p.reach_frames < 2 or p.close_frames < 1 or p.squeeze_frames < 0 or lift < 1:
            raise ValueError(f"trajectory frames: need reach_frames >= 2, close_frames >= 1 and at least one lift "
                             f"frame in num_frames = {p.num_frames} (got reach {p.reach_frames}, close "
                             f"{p.close_frames}, squeeze {p.squeeze_frames})")
        return p

    @property
    def key_frame(self) -> int:
        return self.reach_frames + self.close_frames - 1


@dataclass
class KeyPoses:
    """N key poses of one hand: root position (N, 3) m, rotation (N, 3, 3), joints (N, A)."""
    root_pos_world: np.ndarray
    root_rot_world: np.ndarray
    q: np.ndarray


def _joint_step(hand: HandGeometry, rad: float, m: float) -> np.ndarray:
    """(A,) per-joint amount: ``rad`` for revolute, ``m`` for prismatic joints, along closing."""
    kinds = {j.name: j.kind for j in hand.kin.model.joints}
    amount = np.array([m if kinds[n] == "prismatic" else rad for n in hand.joint_names])
    return amount * hand.closing.cpu().numpy()


def _clip(hand: HandGeometry, q: np.ndarray) -> np.ndarray:
    return np.clip(q, hand.lower.cpu().numpy(), hand.upper.cpu().numpy())


def _penetration(hand: HandGeometry, bank, object_index: np.ndarray, pos: torch.Tensor, rot: torch.Tensor,
                 q: torch.Tensor, scene: torch.Tensor) -> torch.Tensor:
    """(M,) E_sdf of M hand poses (differentiable in the pose)."""
    link_pos, link_rot = hand.links(pos, rot, q)
    centers = hand.spheres_world(link_pos, link_rot)
    obj = torch.as_tensor(object_index, device=hand.device, dtype=torch.int32)
    return sphere_penetration(centers, hand.sphere_radius, bank, obj, scene, 1.0)


def _tensor(x, hand):
    return torch.as_tensor(np.asarray(x), device=hand.device, dtype=torch.float32)


def plan_approach(hand: HandGeometry, keys: KeyPoses, meshes_world: list[trimesh.Trimesh], object_index: np.ndarray,
                  table: trimesh.Trimesh | None, rng: np.random.Generator,
                  params: LiftTrajectoryParams = LiftTrajectoryParams()) -> dict[str, np.ndarray]:
    """The task-independent stages of N key poses: start, reach, close and squeeze.

    Args:
        hand: the hand (its device runs the penetration queries).
        keys: the key poses (world frame).
        meshes_world: the objects, posed in the world frame; ``object_index`` (N,) picks each key
            pose's object.
        table: the table mesh (top at z = 0), or None in free space.

    Returns ``pos`` (N, F, 3), ``rot`` (N, F, 3, 3), ``q`` (N, F, A) for the first
    F = reach + close + squeeze frames, the squeezed joint targets ``q_squeezed`` (N, A),
    ``pregrasp_clear`` (N,) bool (the pre-grasp touches nothing) and ``max_reach_penetration_m``
    (N,) worst E_sdf over the reach frames after the optimisation.
    """
    p = params
    n = len(keys.q)
    if n == 0:
        raise ValueError("plan_approach: no key poses")
    for name, arr in (("root_pos_world", keys.root_pos_world), ("root_rot_world", keys.root_rot_world),
                      ("q", keys.q)):
        if not np.isfinite(arr).all():
            raise ValueError(f"plan_approach: key poses' {name} contains NaN or inf values")
    if keys.q.shape[1] != hand.num_dof:
        raise ValueError(f"plan_approach: key poses have {keys.q.shape[1]} joints, hand {hand.name!r} has {hand.num_dof}")
    bank = MeshBank.from_trimesh(list(meshes_world) + ([table] if table is not None else []), hand.device)
    scene = torch.arange(len(meshes_world), len(meshes_world) + (table is not None), device=hand.device,
                         dtype=torch.int32)
    object_index = np.asarray(object_index, dtype=np.int64)

    key_pos, key_rot = np.asarray(keys.root_pos_world, float), np.asarray(keys.root_rot_world, float)
    key_q = np.asarray(keys.q, float)
    approach = np.einsum("nij,j->ni", key_rot, hand.palm_dir_root.cpu().numpy().astype(float))
    q_open = _clip(hand, key_q - _joint_step(hand, p.pregrasp_open_rad, p.pregrasp_open_m))
    # pre-grasp: back off along -approach until clear (at most 3 extra steps of the backoff)
    backoff = np.full(n, p.pregrasp_backoff_m)
    clear = np.zeros(n, dtype=bool)
    with torch.no_grad():
        for _ in range(4):
            pre_pos = key_pos - approach * backoff[:, None]
            pen = _penetration(hand, bank, object_index, _tensor(pre_pos, hand), _tensor(key_rot, hand),
                               _tensor(q_open, hand), scene).cpu().numpy()
            clear = pen <= p.clear_tolerance_m
            if clear.all():
                break
            backoff = np.where(clear, backoff, backoff + p.pregrasp_backoff_m)
    pre_pos = key_pos - approach * backoff[:, None]

    # start: away along -approach within a cone, tilted up, above the table
    palm_root = hand.palm_center_root.cpu().numpy().astype(float)
    pre_palm = pre_pos + np.einsum("nij,j->ni", key_rot, palm_root)
    back = -approach + np.array([0.0, 0.0, 0.5])
    back /= np.linalg.norm(back, axis=1, keepdims=True)
    axis = np.cross(back, rng.normal(size=(n, 3)))
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
    tilt = np.radians(p.start_cone_deg) * np.sqrt(rng.uniform(size=n))
    direction = Rotation.from_rotvec(axis * tilt[:, None]).apply(back)
    dist = rng.uniform(p.start_distance_lower_m, p.start_distance_upper_m, size=n)
    start_palm = pre_palm + direction * dist[:, None]
    spin_axis = rng.normal(size=(n, 3))
    spin_axis /= np.linalg.norm(spin_axis, axis=1, keepdims=True)
    spin = Rotation.from_rotvec(spin_axis * np.radians(p.start_rotation_deg) * rng.uniform(size=(n, 1)))
    start_rot = (spin * Rotation.from_matrix(key_rot)).as_matrix()
    start_pos = start_palm - np.einsum("nij,j->ni", start_rot, palm_root)
    span = (hand.upper - hand.lower).cpu().numpy()
    start_q = _clip(hand, q_open + rng.uniform(-1, 1, size=q_open.shape) * p.start_joint_jitter * span)
    if table is not None:
        with torch.no_grad():
            link_pos, link_rot = hand.links(_tensor(start_pos, hand), _tensor(start_rot, hand), _tensor(start_q, hand))
            low = (hand.spheres_world(link_pos, link_rot)[..., 2] - hand.sphere_radius).min(1).values.cpu().numpy()
        start_pos[:, 2] += np.maximum(p.start_min_height_m - low, 0.0)

    # reach: interpolate, then optimise the inner frames
    r = p.reach_frames
    s = np.linspace(0.0, 1.0, r)
    reach_pos = start_pos[:, None] + s[None, :, None] * (pre_pos - start_pos)[:, None]
    reach_q = start_q[:, None] + s[None, :, None] * (q_open - start_q)[:, None]
    reach_rot = np.stack([Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a, b])))(s).as_matrix()
                          for a, b in zip(start_rot, key_rot)])
    reach_pos, reach_rot, reach_q, reach_pen = _optimise_reach(hand, bank, scene, object_index, reach_pos,
                                                               reach_rot, reach_q, p)

    # grasp: close onto the key pose, then squeeze
    c = np.linspace(0.0, 1.0, p.close_frames + 1)[1:]
    close_pos = pre_pos[:, None] + c[None, :, None] * (key_pos - pre_pos)[:, None]
    close_q = q_open[:, None] + c[None, :, None] * (key_q - q_open)[:, None]
    q_squeezed = _clip(hand, key_q + _joint_step(hand, p.squeeze_rad, p.squeeze_m))
    sq = np.linspace(0.0, 1.0, p.squeeze_frames + 1)[1:]
    squeeze_q = key_q[:, None] + sq[None, :, None] * (q_squeezed - key_q)[:, None]
    squeeze_pos = np.repeat(key_pos[:, None], p.squeeze_frames, axis=1)

    pos = np.concatenate([reach_pos, close_pos, squeeze_pos], axis=1)
    q = np.concatenate([reach_q, close_q, squeeze_q], axis=1)
    rot = np.concatenate([reach_rot, np.repeat(key_rot[:, None], p.close_frames + p.squeeze_frames, axis=1)],
                         axis=1)
    return {"pos": pos, "rot": rot, "q": q, "q_squeezed": q_squeezed, "pregrasp_clear": clear,
            "max_reach_penetration_m": reach_pen}


def empty_plan(hand: HandGeometry, params: LiftTrajectoryParams) -> dict[str, np.ndarray]:
    return {"frames": np.zeros((0, params.num_frames, 6 + hand.num_dof), np.float32),
            "key_frame": np.zeros(0, np.int32), "base_quat_wxyz_world": np.zeros((0, 4)),
            "pregrasp_clear": np.zeros(0, bool),
            "max_reach_penetration_m": np.zeros(0)}


def assemble(approach: dict[str, np.ndarray], post_pos: np.ndarray, post_rot: np.ndarray, post_q: np.ndarray,
             params: LiftTrajectoryParams) -> dict[str, np.ndarray]:
    """Approach + task frames -> ``frames`` (N, T, 6 + A) with continuous root angles.

    The root targets are expressed in a per-trajectory base frame (``base_quat_wxyz_world``, at the
    world origin) turned like the key pose, so the key pose has root angles (0, 0, 0) and the x-y-z
    root joints stay far from their gimbal lock (ry = +-pi/2) over the whole trajectory (which
    turns by less than ~70 degrees from the key pose). The simulator places the hand's fixed base
    link at that pose.
    """
    pos = np.concatenate([approach["pos"], post_pos], axis=1)
    rot = np.concatenate([approach["rot"], post_rot], axis=1)
    q = np.concatenate([approach["q"], post_q], axis=1)
    if pos.shape[1] != params.num_frames:
        raise ValueError(f"trajectory has {pos.shape[1]} frames, expected {params.num_frames}")
    base = rot[:, params.key_frame]  # (N, 3, 3)
    pos_base = np.einsum("nji,ntj->nti", base, pos)
    rot_base = np.einsum("nji,ntjk->ntik", base, rot)
    frames = np.concatenate([pos_base, continuous_euler_xyz(rot_base), q], axis=2).astype(np.float32)
    n = len(pos)
    return {"frames": frames, "key_frame": np.full(n, params.key_frame, np.int32),
            "base_quat_wxyz_world": matrix_to_quat_wxyz(base),
            "pregrasp_clear": approach["pregrasp_clear"], "max_reach_penetration_m": approach["max_reach_penetration_m"]}


def world_root_poses(frames: np.ndarray, base_quat_wxyz_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root positions (N, T, 3) and rotations (N, T, 3, 3) in the world frame from ``frames``
    (N, T, 6 + A) expressed in the trajectories' base frames (N, 4)."""
    f = np.asarray(frames, np.float64)
    q = np.asarray(base_quat_wxyz_world, np.float64)
    base = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    pos = np.einsum("nij,ntj->nti", base, f[..., :3])
    rot = np.einsum("nij,ntjk->ntik", base, euler_xyz_matrix(f[..., 3:6]))
    return pos, rot


def post_frames(params: LiftTrajectoryParams) -> int:
    """Frames left for the task motion after reach, close and squeeze."""
    return params.num_frames - params.reach_frames - params.close_frames - params.squeeze_frames


def smoothstep(n: int) -> np.ndarray:
    """(n,) 3u^2 - 2u^3 at u = 1/n .. 1: a rise from rest to rest."""
    u = np.linspace(0.0, 1.0, n + 1)[1:]
    return 3 * u**2 - 2 * u**3


def plan_lift(hand: HandGeometry, keys: KeyPoses, meshes_world: list[trimesh.Trimesh], object_index: np.ndarray,
              table: trimesh.Trimesh | None, rng: np.random.Generator,
              params: LiftTrajectoryParams = LiftTrajectoryParams()) -> dict[str, np.ndarray]:
    """Lift trajectories of N key poses (see the module docstring).

    Args:
        hand: the hand (its device runs the penetration queries).
        keys: the key poses (world frame).
        meshes_world: the objects, posed in the world frame; ``object_index`` (N,) picks each key
            pose's object.
        table: the table mesh (top at z = 0), or None in free space.

    Returns: ``frames`` (N, T, 6 + A) float32; ``key_frame`` (N,) int; ``pregrasp_clear`` (N,) bool
    (the pre-grasp touches nothing); ``max_reach_penetration_m`` (N,) worst E_sdf over the reach
    frames after the optimisation.
    """
    if len(keys.q) == 0:
        return empty_plan(hand, params)
    app = plan_approach(hand, keys, meshes_world, object_index, table, rng, params)
    n_lift = post_frames(params)
    rise = smoothstep(n_lift) * (params.lift_height_m + params.lift_margin_m)
    key_pos = np.asarray(keys.root_pos_world, float)
    lift_pos = key_pos[:, None] + rise[None, :, None] * np.array([0.0, 0.0, 1.0])
    lift_rot = np.repeat(np.asarray(keys.root_rot_world, float)[:, None], n_lift, axis=1)
    lift_q = np.repeat(app["q_squeezed"][:, None], n_lift, axis=1)
    return assemble(app, lift_pos, lift_rot, lift_q, params)


def _optimise_reach(hand, bank, scene, object_index, pos, rot, q, p: LiftTrajectoryParams):
    """Adam on the inner reach frames; returns them and the worst E_sdf per trajectory (m)."""
    n, r = pos.shape[:2]
    obj = np.repeat(object_index, r)
    x_pos = _tensor(pos, hand)
    x_rot = matrix_to_rot6d(_tensor(rot.reshape(-1, 3, 3), hand)).reshape(n, r, 6)
    x_q = _tensor(q, hand)
    inner = [t[:, 1:-1].clone().requires_grad_(True) for t in (x_pos, x_rot, x_q)]
    ends = [(t[:, :1], t[:, -1:]) for t in (x_pos, x_rot, x_q)]
    opt = torch.optim.Adam(inner, lr=p.reach_lr)

    def with_ends():
        return [torch.cat([a, x, b], dim=1) for x, (a, b) in zip(inner, ends)]

    def sdf(parts):
        fp, fr, fq = parts
        return _penetration(hand, bank, obj, fp.reshape(-1, 3), rot6d_to_matrix(fr.reshape(-1, 6)),
                            fq.reshape(n * r, -1), scene).reshape(n, r)

    if r > 2 and p.reach_iterations > 0:
        for _ in range(p.reach_iterations):
            opt.zero_grad()
            parts = with_ends()
            smooth = sum(((t[:, 1:] - t[:, :-1]) ** 2).sum() for t in parts)
            loss = p.w_smooth * smooth + p.w_sdf * sdf(parts).sum()
            loss.backward()
            opt.step()
    with torch.no_grad():
        parts = with_ends()
        pen = sdf(parts).max(1).values.cpu().numpy().astype(float)
        out_rot = rot6d_to_matrix(parts[1].reshape(-1, 6)).reshape(n, r, 3, 3).cpu().numpy().astype(float)
        return (parts[0].cpu().numpy().astype(float), out_rot, parts[2].cpu().numpy().astype(float), pen)
