"""Initial hand poses, as DexGraspNet: palm facing the object from off its convex hull.

For each grasp: a point p on the object's convex hull with outward normal n is drawn (area-uniform);
the approach direction a (towards the object) is -n tilted by a random angle in
[``theta_lower``, ``theta_upper``] about a random perpendicular axis; the hand is rotated so its
palmar direction points along a, with a random roll about a; the palm centre is placed at distance
d ~ U[``distance_lower_m``, ``distance_upper_m``] from p, backed off along -a. Joints start at a
slightly closed configuration (a quarter of the way along the closing direction) plus Gaussian
jitter of ``jitter_strength`` x range, clipped to the limits. The n contact indices are uniform.

Table-top scenes: only hull points that do not face the table (n_z > ``min_normal_z``) are drawn,
and a start is kept only if every sphere of the hand is above the table plus
``table_clearance_m``; starts are drawn ``oversample`` times over and the first valid ones kept, so
no initial hand passes through the table (if too few are valid, the best are lifted clear).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from dexdata.grasp.hand import HandGeometry, matrix_to_rot6d
from dexdata.params import from_config


@dataclass(frozen=True)
class InitParams:
    distance_lower_m: float = 0.2
    distance_upper_m: float = 0.3
    theta_lower: float = -np.pi / 6
    theta_upper: float = np.pi / 6
    jitter_strength: float = 0.1
    closed_fraction: float = 0.25
    min_normal_z: float = -0.2
    table_clearance_m: float = 0.005
    oversample: int = 4
    num_contacts: int = 4

    @staticmethod
    def from_config(cfg: dict) -> "InitParams":
        return from_config(InitParams, cfg)


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking unit u (3,) onto unit rows of v (N, 3)."""
    from scipy.spatial.transform import Rotation

    axis = np.cross(u[None], v)
    s = np.linalg.norm(axis, axis=1, keepdims=True)
    c = v @ u
    angle = np.arctan2(s[:, 0], c)
    fallback = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
    axis = np.where(s > 1e-9, axis / np.maximum(s, 1e-12), fallback / np.linalg.norm(fallback))
    return Rotation.from_rotvec(axis * angle[:, None]).as_matrix()


def _axis_angle(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axes * angles[:, None]).as_matrix()


def tilted_inward(outward: np.ndarray, rng: np.random.Generator, theta_lower: float, theta_upper: float) -> np.ndarray:
    """(m, 3) approach directions: ``-outward`` (m, 3) tilted by theta ~ U[lower, upper] about a
    random axis perpendicular to it."""
    rand = rng.normal(size=outward.shape)
    perp = np.cross(outward, rand)
    perp /= np.maximum(np.linalg.norm(perp, axis=1, keepdims=True), 1e-12)
    theta = rng.uniform(theta_lower, theta_upper, size=len(outward))
    return np.einsum("nij,nj->ni", _axis_angle(perp, theta), -outward)


def palm_facing_starts(hand: HandGeometry, point_world: np.ndarray, approach: np.ndarray, rng: np.random.Generator,
                       distance_m: tuple[float, float], closed_fraction: float, jitter: float,
                       num_contacts: int) -> tuple[dict[str, torch.Tensor], np.ndarray]:
    """Starts whose palm faces along ``approach`` (m, 3) with a random roll, its centre
    U[distance_m] back from ``point_world`` ((m, 3) or (3,)); joints ``closed_fraction`` of the way
    along the closing direction plus Gaussian jitter (x range), clipped; uniform contact indices.
    Returns the tensors on the hand's device, as :func:`initial_poses` does, and the root
    rotations (m, 3, 3) float64."""
    m = len(approach)
    rot = _rotation_between(hand.palm_dir_root.cpu().numpy().astype(np.float64), approach)
    rot = np.einsum("nij,njk->nik", _axis_angle(approach, rng.uniform(-np.pi, np.pi, size=m)), rot)
    dist = rng.uniform(distance_m[0], distance_m[1], size=m)
    palm_centre = np.asarray(point_world, np.float64) - approach * dist[:, None]
    root_pos = palm_centre - np.einsum("nij,j->ni", rot, hand.palm_center_root.cpu().numpy().astype(np.float64))
    lo, hi = hand.lower.cpu().numpy(), hand.upper.cpu().numpy()
    span = hi - lo
    mu = np.clip(np.clip(0.0, lo, hi) + closed_fraction * hand.closing.cpu().numpy() * span, lo, hi)
    q = np.clip(mu + rng.normal(size=(m, len(lo))) * jitter * span, lo, hi)
    contacts = rng.integers(0, hand.num_contacts, size=(m, num_contacts))
    dev, f32 = hand.device, torch.float32
    return {
        "root_pos_world": torch.as_tensor(root_pos, device=dev, dtype=f32),
        "root_rot6d": matrix_to_rot6d(torch.as_tensor(rot, device=dev, dtype=f32)),
        "q": torch.as_tensor(q, device=dev, dtype=f32),
        "contact_ids": torch.as_tensor(contacts, device=dev, dtype=torch.long),
    }, rot


def initial_poses(hand: HandGeometry, hull_world: trimesh.Trimesh, n: int, rng: np.random.Generator,
                  params: InitParams, table: bool) -> dict[str, torch.Tensor]:
    """``n`` starts for one object (see the module docstring).

    Returns tensors on the hand's device: root_pos_world (n, 3), root_rot6d (n, 6), q (n, A),
    contact_ids (n, num_contacts).
    """
    m = n * (params.oversample if table else 1)
    faces = np.arange(len(hull_world.faces))
    weights = hull_world.area_faces.copy()
    if table:
        weights[hull_world.face_normals[:, 2] <= params.min_normal_z] = 0.0
        if weights.sum() <= 0:
            weights = hull_world.area_faces.copy()
    face = rng.choice(faces, size=m, p=weights / weights.sum())
    tri = hull_world.triangles[face]
    w = rng.dirichlet(np.ones(3), size=m)
    p = np.einsum("nk,nkj->nj", w, tri)
    normal = hull_world.face_normals[face]
    approach = tilted_inward(normal, rng, params.theta_lower, params.theta_upper)
    t, rot = palm_facing_starts(hand, p, approach, rng, (params.distance_lower_m, params.distance_upper_m),
                                params.closed_fraction, params.jitter_strength, params.num_contacts)
    if not table:
        return t
    dev, f32 = hand.device, torch.float32
    with torch.no_grad():
        link_pos, link_rot = hand.links(t["root_pos_world"], torch.as_tensor(rot, device=dev, dtype=f32), t["q"])
        centers = hand.spheres_world(link_pos, link_rot)
        clearance = (centers[..., 2] - hand.sphere_radius).min(1).values  # (m,)
    ok = (clearance >= params.table_clearance_m).cpu().numpy()
    order = np.concatenate([np.flatnonzero(ok), np.flatnonzero(~ok)[np.argsort(-clearance.cpu().numpy()[~ok])]])
    keep = torch.as_tensor(order[:n], device=dev)
    out = {k: v[keep] for k, v in t.items()}
    lift = torch.clamp(params.table_clearance_m - clearance[keep], min=0.0)
    out["root_pos_world"] = out["root_pos_world"] + torch.stack(
        [torch.zeros_like(lift), torch.zeros_like(lift), lift], dim=1)
    return out
