"""Contact candidates on the palmar (grasping) surfaces of a hand link, in the link frame.

A surface point ``x`` with outward unit normal ``n`` is *palmar* when flexing the link's joint
pushes it along its normal, i.e. the surface leads into the grasp:

    v(x) = axis_link x (x - point_link)          (velocity of x under a positive joint motion)
    palmar  <=>  n . v / |v| >= min_cos

**Sign convention:** the caller passes the joint axis so that a *positive* joint motion flexes
(closes) the finger -- for a URDF revolute joint whose positive direction closes the hand, that is
the joint axis as written, expressed in the child (this) link frame; otherwise its negative.
When ``palmar_dir_link`` is passed as well, it is used as a sanity check: if the velocity at the
link's surface centroid points against it, the axis is taken as given the wrong way round, flipped
and a warning logged. Points close to the axis barely move and mostly belong to the joint
faces that meet the parent link: only points with ``|v| >= min_lever_frac * max |v|`` (over the
link's surface samples) qualify. For a link without a
flexing joint (the palm) ``palmar_dir_link`` alone decides: ``n . dir >= min_cos``.

Outward normals come from the mesh faces; each is checked against the winding-number solid of
:class:`dexdata.hands.mesh_query.MeshQuery` (a point slightly along the normal must be outside) and
flipped when it points inwards, so inconsistently wound visual meshes still work.

Among the palmar samples ``n_points`` are taken by farthest-point sampling (first point drawn with
the ``rng``), which spreads them over the palmar surface.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
import pandas as pd
import trimesh

from dexdata.hands.mesh_query import MeshQuery
from dexdata.hands.spheres import sample_surface

log = logging.getLogger(__name__)

CONTACT_COLUMNS = ["link", "point_index", "x_m", "y_m", "z_m", "nx", "ny", "nz"]
_N_SURFACE_SAMPLES = 4096
_NORMAL_PROBE_M = 2.0e-4


def farthest_point_sampling(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices (min(k, N),) of a farthest-point subset of points (N, 3); first index from rng."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    k = min(int(k), n)
    if k <= 0:
        return np.zeros(0, dtype=int)
    idx = np.empty(k, dtype=int)
    idx[0] = int(rng.integers(n))
    d = np.linalg.norm(p - p[idx[0]], axis=1)
    for i in range(1, k):
        idx[i] = int(np.argmax(d))
        d = np.minimum(d, np.linalg.norm(p - p[idx[i]], axis=1))
    return idx


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"contact_candidates: {what} must be a non-zero 3-vector, got {v}")
    return v / n


def _outward_normals(mesh: trimesh.Trimesh, pts: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Face normals at the samples, flipped where they point into the solid."""
    nrm = np.asarray(mesh.face_normals, dtype=np.float64)[face]
    try:
        q = MeshQuery(mesh, allow_hull_fallback=False)
    except ValueError:
        return nrm
    _, inside_out, _ = q.query(pts + _NORMAL_PROBE_M * nrm)
    _, inside_in, _ = q.query(pts - _NORMAL_PROBE_M * nrm)
    flip = inside_out & ~inside_in
    return np.where(flip[:, None], -nrm, nrm)


def contact_candidates(
    mesh: trimesh.Trimesh,
    flex_axis_link: np.ndarray | None,
    flex_point_link: np.ndarray | None,
    rng: np.random.Generator,
    n_points: int = 16,
    palmar_dir_link: np.ndarray | None = None,
    min_cos: float = 0.5,
    *,
    min_lever_frac: float = 0.15,
) -> tuple[np.ndarray, np.ndarray]:
    """Palmar contact candidates of one link (see the module docstring).

    Args:
        mesh: link mesh, link frame, metres.
        flex_axis_link: (3,) axis of the joint flexing this link (positive motion closes the hand),
            or None for a link without one (then ``palmar_dir_link`` is required).
        flex_point_link: (3,) a point on that axis (default: the link origin).
        rng: source of every random choice.
        n_points: number of candidates wanted.
        palmar_dir_link: (3,) the palmar direction: the criterion without a flex axis, a sign
            check of the axis with one.
        min_cos: the cosine threshold.
        min_lever_frac: with a flex axis, the smallest distance to the axis (as a share of the
            largest one on the link) of a qualifying point.

    Returns:
        points (M, 3) and unit outward normals (M, 3), link frame, ``M <= n_points``; both empty
        (shape (0, 3)) when the mesh is empty or no surface point qualifies.
    """
    empty = (np.zeros((0, 3)), np.zeros((0, 3)))
    if flex_axis_link is None and palmar_dir_link is None:
        raise ValueError("contact_candidates: give flex_axis_link or palmar_dir_link")
    if mesh is None or len(mesh.faces) == 0 or float(mesh.area) <= 0.0 or n_points <= 0:
        return empty
    pts, face = sample_surface(mesh, _N_SURFACE_SAMPLES, rng)
    nrm = _outward_normals(mesh, pts, face)
    if flex_axis_link is not None:
        axis = _unit(flex_axis_link, "flex_axis_link")
        p0 = np.zeros(3) if flex_point_link is None else np.asarray(flex_point_link, float).reshape(3)
        if palmar_dir_link is not None:
            d = _unit(palmar_dir_link, "palmar_dir_link")
            v_c = np.cross(axis, pts.mean(axis=0) - p0)
            if float(v_c @ d) < 0.0:
                log.warning(
                    "contact_candidates: flexing about %s moves the link away from the palmar "
                    "direction %s; flipping the axis",
                    axis,
                    d,
                )
                axis = -axis
        v = np.cross(axis[None, :], pts - p0[None, :])
        speed = np.linalg.norm(v, axis=1)
        ok = (speed > 1e-9) & (speed >= min_lever_frac * float(speed.max()))
        cos = np.full(len(pts), -np.inf)
        cos[ok] = np.einsum("ij,ij->i", nrm[ok], v[ok]) / speed[ok]
    else:
        d = _unit(palmar_dir_link, "palmar_dir_link")
        cos = nrm @ d
    keep = np.flatnonzero(cos >= min_cos)
    if len(keep) == 0:
        return empty
    sel = keep[farthest_point_sampling(pts[keep], n_points, rng)]
    return pts[sel].copy(), nrm[sel].copy()


def contact_table(per_link: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> pd.DataFrame:
    """One row per candidate: columns ``CONTACT_COLUMNS`` (link frame, metres, unit normals)."""
    frames = []
    for link, (pts, nrm) in per_link.items():
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        nrm = np.asarray(nrm, dtype=np.float64).reshape(-1, 3)
        if len(pts) != len(nrm):
            raise ValueError(f"contact_table: link {link!r} has {len(pts)} points, {len(nrm)} normals")
        frames.append(
            pd.DataFrame(
                {
                    "link": [str(link)] * len(pts),
                    "point_index": np.arange(len(pts), dtype=np.int64),
                    "x_m": pts[:, 0],
                    "y_m": pts[:, 1],
                    "z_m": pts[:, 2],
                    "nx": nrm[:, 0],
                    "ny": nrm[:, 1],
                    "nz": nrm[:, 2],
                }
            )
        )
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype="float64") for c in CONTACT_COLUMNS}).astype(
            {"link": str, "point_index": "int64"}
        )
    out = pd.concat(frames, ignore_index=True)
    return out.astype({"link": str, "point_index": "int64"})[CONTACT_COLUMNS]
