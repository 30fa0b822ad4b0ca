"""Q1 grasp quality (Ferrari & Canny 1992), as the DexGraspNet / UniDexGrasp / UGG benchmark computes it.

Contacts (one per hand link at most): for each link, the object surface points (the object's
point cloud, world frame) whose signed distance to the link's collision geometry
(:class:`dexdata.metrics.penetration.HandGeometry`, positive inside) is above
``-CONTACT_THRESHOLD_M`` are in contact; the link's contact is the deepest of them (the closest
point; the benchmark's ``nms`` mode), with the object's outward surface normal there.

Wrenches: each contact's friction cone is approximated by ``CONE_EDGES`` = 8 unit-normal-plus-
tangent forces ``f_k = n + MU * (cos t_k u + sin t_k v)``, ``t_k = 2 pi k / 8`` with
``MU`` = 1.0 (the benchmark's ``mu``), ``n`` the inward normal (the direction a finger pushes;
Q1 is the same for either sign since the wrench set is then mirrored through the origin). Each
force gives the 6-D wrench ``(f, TORQUE_SCALE_PER_M * (p - c) x f)`` with ``c`` the object's
centre of mass and ``TORQUE_SCALE_PER_M`` = 10 m^-1 (the benchmark's ``lambda_torque``: about
1 / the typical object radius of 0.1 m, kept fixed so values compare with published ones).

Q1: the zero wrench is added to the set, the convex hull is taken (``scipy.spatial.ConvexHull``)
and Q1 = min over hull facets of the facet's distance to the origin, ``|b| / |a|`` for facet
``a . w + b = 0``. Because the origin is one of the points, Q1 = 0 whenever the origin is not
strictly inside the hull of the contact wrenches (no force closure). Fewer than
``MIN_CONTACTS`` = 2 contacts, a degenerate (lower-dimensional) hull or NaNs also give 0.
Unitless (forces are unit-normal cones; torques scaled by ``TORQUE_SCALE_PER_M``).
"""

from __future__ import annotations

import numpy as np
import scipy.spatial

CONTACT_THRESHOLD_M = 0.01
MU = 1.0
CONE_EDGES = 8
TORQUE_SCALE_PER_M = 10.0
MIN_CONTACTS = 2


def friction_cone_forces(normals: np.ndarray, mu: float = MU, edges: int = CONE_EDGES) -> np.ndarray:
    """(K, E, 3) cone edge forces for unit normals (K, 3): ``n + mu (cos t u + sin t v)``."""
    n = np.asarray(normals, np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    u = np.cross(n, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    t = 2.0 * np.pi * np.arange(edges) / edges
    return n[:, None] + mu * (np.cos(t)[None, :, None] * u[:, None] + np.sin(t)[None, :, None] * v[:, None])


def q1_from_contacts(points_m: np.ndarray, inward_normals: np.ndarray, center_m: np.ndarray | None = None,
                     mu: float = MU, edges: int = CONE_EDGES, torque_scale_per_m: float = TORQUE_SCALE_PER_M) -> float:
    """Q1 of contacts at ``points_m`` (K, 3) [m] pushing along ``inward_normals`` (K, 3), torques
    about ``center_m`` (3,) [m] (default the origin). See the module docstring."""
    p = np.asarray(points_m, np.float64).reshape(-1, 3)
    n = np.asarray(inward_normals, np.float64).reshape(-1, 3)
    if len(p) != len(n):
        raise ValueError(f"{len(p)} contact points but {len(n)} normals")
    if len(p) < MIN_CONTACTS or not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        return 0.0
    if np.any(np.linalg.norm(n, axis=1) < 1e-12):
        return 0.0
    c = np.zeros(3) if center_m is None else np.asarray(center_m, np.float64)
    forces = friction_cone_forces(n, mu, edges)  # (K, E, 3)
    torques = torque_scale_per_m * np.cross((p - c)[:, None, :], forces)
    wrenches = np.concatenate([forces, torques], axis=2).reshape(-1, 6)
    wrenches = np.concatenate([wrenches, np.zeros((1, 6))], axis=0)
    try:
        hull = scipy.spatial.ConvexHull(wrenches)
    except scipy.spatial.QhullError:
        return 0.0
    eq = hull.equations
    offsets = np.abs(eq[:, 6]) / np.linalg.norm(eq[:, :6], axis=1)
    return float(offsets.min())


def find_contacts(signed_dist: np.ndarray, points_world: np.ndarray, normals_world: np.ndarray,
                  threshold_m: float = CONTACT_THRESHOLD_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One contact per link from (L, N) point-to-link signed distances (positive inside).

    Returns (K, 3) contact points, (K, 3) inward normals (minus the outward point normals) and the
    (K,) link indices, for the links whose deepest point is within ``threshold_m``.
    """
    if signed_dist.size == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    best = np.argmax(signed_dist, axis=1)
    depth = signed_dist[np.arange(len(best)), best]
    links = np.nonzero(depth > -threshold_m)[0]
    idx = best[links]
    return points_world[idx], -normals_world[idx], links


def grasp_q1(geometry, link_poses_world: np.ndarray, points_world: np.ndarray, normals_world: np.ndarray,
             center_world: np.ndarray, threshold_m: float = CONTACT_THRESHOLD_M, mu: float = MU,
             torque_scale_per_m: float = TORQUE_SCALE_PER_M) -> tuple[float, int]:
    """Q1 of one posed hand on an object point cloud (N, 3) with outward normals (N, 3), world frame.

    Returns (q1, number of contacts).
    """
    sd = geometry.signed_distances(link_poses_world, points_world, margin_m=threshold_m)
    pts, nrm, links = find_contacts(sd, points_world, normals_world, threshold_m)
    return q1_from_contacts(pts, nrm, center_world, mu=mu, torque_scale_per_m=torque_scale_per_m), int(len(links))
