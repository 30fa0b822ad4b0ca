"""Automatic collision-sphere fitting for one hand link (pure geometry, no hand parsing).

Every hand link is approximated by a handful (~10) of balls that the warp SDF energies use
(Dex1B style). Everything here is in the *link frame* and in metres.

Method (``fit_link_spheres``)
-----------------------------
1. **Solid.** The link mesh is cleaned (vertices merged, degenerate faces dropped, face winding
   made consistent) and put into a warp BVH (CPU). "Inside" is decided by the generalised
   winding number ``|w| >= 0.5`` (robust to small holes, duplicated/overlapping shells and to a
   globally inverted orientation), distances are exact closest-point distances to the triangles.
   Faces buried in the solid (solid on both sides, e.g. the inner parts of a visual mesh) are
   dropped, so radii and coverage refer to the outer surface.
   If the winding number finds (almost) no interior -- an open sheet, a badly broken visual mesh --
   the convex hull of the mesh is used instead (:attr:`MeshQuery.source` says which).
2. **Candidates on/near the medial axis.** (a) surface samples are pushed inwards: a ray is cast
   from each sample along its inward normal to the opposite wall, and points at 20/35/50 % of that
   local thickness become candidate centres (50 % lies on the medial axis of tube-like parts);
   both normal directions are tried so flipped faces do not matter; (b) the inner cells of a
   regular grid over the bounding box. A candidate is kept when it is inside the solid; its radius
   is its distance to the surface, so **every candidate ball is inscribed** (no overshoot up to
   float32 round-off).
3. **Greedy set cover.** Surface samples (area-uniform) are the elements; a sample is covered by a
   ball when ``|p - c| <= r + tol_m``. Greedy picks the ball that lowers the total cost the most,
   per sample ``cost(g) = [g > tol] + 0.25 * min(g, 2 tol) / (2 tol)`` with ``g`` the sample's
   distance to the union of chosen balls -- i.e. coverage first, then a tighter fit.
4. **Refinement.** A few swap passes: each chosen ball is replaced by the best candidate given the
   others when that lowers the cost.
5. **Growth.** If the coverage is still below ``coverage_target`` and ``max_spheres`` allows, balls
   are added one at a time (and the set refined again) until met or the maximum is reached.

Metrics (``sphere_fit_metrics``), exact definitions
----------------------------------------------------
* ``coverage``: share of ``n_samples`` area-uniform surface samples ``p`` whose distance to the
  *union* of balls, ``min_k max(|p - c_k| - r_k, 0)``, is ``<= tol_m`` (3 mm by default).
* ``overshoot_p95_m`` / ``overshoot_max_m``: every ball's surface is sampled with the same number
  of points (a Fibonacci lattice, randomly rotated per ball); a point outside the solid scores its
  distance to the mesh surface, a point inside scores 0; the 95th percentile / maximum over all
  sphere-surface points of all balls.

All random choices come from the ``numpy.random.Generator`` passed in; results are deterministic
given the generator state.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
import pandas as pd
import trimesh

from dexdata.hands.mesh_query import MeshQuery, bbox_grid

log = logging.getLogger(__name__)

COVERAGE_TARGET = 0.95
OVERSHOOT_TARGET_M = 0.003
TOL_M = 0.003

_N_FIT_SAMPLES = 1536
_N_PUSH_SAMPLES = 768
_N_GRID = 3000
_MAX_CANDIDATES = 2400
_PUSH_FRACTIONS = (0.2, 0.35, 0.5)
_POINTS_PER_SPHERE = 256
_REFINE_PASSES = 2
_INFLATE_LEVELS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
# price of one ball inflated by tol_m, in shares of the fit samples; tried in this order
_INFLATE_PRICES = (0.1, 0.06, 0.04, 0.025, 0.015, 0.008, 0.0)
_COVERAGE_MARGIN = 0.01  # held-out coverage goal above the target (sampling noise)
_N_HOLDOUT_SAMPLES = 2048


# ----------------------------------------------------------------------------------------------
# warp kernels (CPU): closest point + winding-number inside test, and ray casts
# ----------------------------------------------------------------------------------------------


# ----------------------------------------------------------------------------------------------
# sampling helpers
# ----------------------------------------------------------------------------------------------


def sample_surface(
    mesh: trimesh.Trimesh, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform surface samples: points (n, 3) and the face index of each (n,)."""
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    total = area.sum()
    if len(tri) == 0 or total <= 0.0:
        raise ValueError("sample_surface: mesh has no surface area")
    face = rng.choice(len(tri), size=n, p=area / total)
    u = rng.random((n, 2))
    flip = u.sum(axis=1) > 1.0
    u[flip] = 1.0 - u[flip]
    t = tri[face]
    pts = t[:, 0] + u[:, :1] * (t[:, 1] - t[:, 0]) + u[:, 1:] * (t[:, 2] - t[:, 0])
    return pts, face


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    rho = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def _random_rotations(k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 3, 3) uniformly random rotation matrices (from random unit quaternions)."""
    q = rng.normal(size=(k, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def union_gap(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Distance (N,) from each point (N, 3) to the union of balls (K, 3), (K,); inf if K == 0."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if len(c) == 0:
        return np.full(len(p), np.inf)
    out = np.empty(len(p))
    for s in range(0, len(p), 4096):
        d = np.linalg.norm(p[s : s + 4096, None, :] - c[None], axis=2) - r[None]
        out[s : s + 4096] = np.maximum(d.min(axis=1), 0.0)
    return out


# ----------------------------------------------------------------------------------------------
# fitting
# ----------------------------------------------------------------------------------------------


def _candidates(
    q: MeshQuery, rng: np.random.Generator, r_min_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Inscribed candidate balls: centres (C, 3) and radii (C,)."""
    m = q.mesh
    pts, face = sample_surface(m, _N_PUSH_SAMPLES, rng)
    nrm = np.asarray(m.face_normals)[face]
    diag = float(np.linalg.norm(m.extents))
    eps = 1e-5
    cands = []
    for sgn in (-1.0, 1.0):
        d = sgn * nrm
        t = q.ray_hit(pts + eps * d, d, 2.0 * diag)
        ok = np.isfinite(t) & (t > 2 * eps)
        for f in _PUSH_FRACTIONS:
            cands.append(pts[ok] + d[ok] * (eps + f * t[ok, None]))
    cands.append(bbox_grid(m.bounds, _N_GRID))
    c = np.concatenate(cands, axis=0)
    dist, inside, _ = q.query(c)
    keep = inside & (dist >= r_min_m)
    c, r = c[keep], dist[keep]
    if len(c) > _MAX_CANDIDATES:
        # keep the largest balls preferentially, the rest uniformly
        order = np.argsort(-r)
        n_big = _MAX_CANDIDATES // 4
        rest = rng.choice(order[n_big:], size=_MAX_CANDIDATES - n_big, replace=False)
        sel = np.concatenate([order[:n_big], np.sort(rest)])
        c, r = c[sel], r[sel]
    return c, r


def _distance_matrix(samples: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Euclidean distances (S, C) float64 between samples (S, 3) and centres (C, 3)."""
    d2 = (
        (samples * samples).sum(1)[:, None]
        + (c * c).sum(1)[None, :]
        - 2.0 * (samples @ c.T)
    )
    return np.sqrt(np.maximum(d2, 0.0))


def _gap_cost(dist: np.ndarray, r: np.ndarray, tol_m: float) -> np.ndarray:
    """Per (sample, candidate) cost (S, C) float32 of the sample's gap to that ball."""
    g = np.maximum(dist - r[None, :], 0.0)
    cap = 2.0 * tol_m
    return ((g > tol_m) + (0.25 / cap) * np.minimum(g, cap)).astype(np.float32)


_COST_EMPTY = np.float32(1.25)


class _Cover:
    """Greedy minimisation of sum_s min_j cost[s, j] + sum_j penalty[j] over chosen columns j."""

    def __init__(self, cost: np.ndarray, penalty: np.ndarray):
        self.cost = cost
        self.penalty = np.asarray(penalty, dtype=np.float64)
        self.chosen: list[int] = []

    def current(self, exclude: int | None = None) -> np.ndarray:
        idx = [j for j in self.chosen if j != exclude]
        if not idx:
            return np.full(self.cost.shape[0], _COST_EMPTY, dtype=np.float32)
        return self.cost[:, idx].min(axis=1)

    def coverage(self) -> float:
        return float((self.current() < 1.0).mean())  # cost < 1  <=>  gap <= tol

    def _best(self, cur: np.ndarray, banned: list[int]) -> tuple[int, float]:
        tot = np.minimum(cur[:, None], self.cost).sum(axis=0).astype(np.float64) + self.penalty
        tot[banned] = np.inf
        j = int(np.argmin(tot))
        return j, float(tot[j])

    def add(self) -> bool:
        if len(self.chosen) >= self.cost.shape[1]:
            return False
        j, _ = self._best(self.current(), self.chosen)
        self.chosen.append(j)
        return True

    def refine(self, passes: int, keep_coverage: float = 1.0) -> None:
        """Swap passes; a swap never takes the coverage below min(current, keep_coverage)."""
        for _ in range(passes):
            improved = False
            for pos in range(len(self.chosen)):
                old = self.chosen[pos]
                cur = self.current(exclude=old)
                now = float(np.minimum(cur, self.cost[:, old]).sum())
                now += float(self.penalty[old])
                banned = [j for j in self.chosen if j != old]
                j, tot = self._best(cur, banned)
                if tot < now - 1e-6 and j != old:
                    before = float((np.minimum(cur, self.cost[:, old]) < 1.0).mean())
                    after = float((np.minimum(cur, self.cost[:, j]) < 1.0).mean())
                    if after >= min(before, keep_coverage):
                        self.chosen[pos] = j
                        improved = True
            if not improved:
                break


def fit_link_spheres(
    mesh: trimesh.Trimesh,
    n_spheres: int,
    rng: np.random.Generator,
    *,
    max_spheres: int | None = None,
    tol_m: float = TOL_M,
    coverage_target: float = COVERAGE_TARGET,
    max_inflate_m: float | None = None,
    query: MeshQuery | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Fit collision spheres to one link mesh (see the module docstring for the method).

    Args:
        mesh: link mesh in the link frame, metres (need not be watertight).
        n_spheres: number of spheres to fit (>= 1).
        rng: source of every random choice.
        max_spheres: upper bound when growing to reach ``coverage_target`` (default: n_spheres).
        tol_m: coverage tolerance: a surface point is covered within ``tol_m`` of the union.
        coverage_target: share of covered surface samples to reach before stopping to grow.
        max_inflate_m: largest radius inflation beyond the inscribed radius, used only when the
            inscribed fit misses the target (default ``tol_m``). A ball inflated by ``d`` reaches
            at most ``d`` outside the link, so the default bounds the overshoot by ``tol_m``;
            0 keeps every ball inscribed.
        query: a prebuilt :class:`MeshQuery` of ``mesh`` (optional, saves rebuilding it).

    Returns:
        centers (K, 3) float64 in the link frame and radii (K,) float64, with
        ``n_spheres <= K <= max_spheres`` (fewer only when the link has fewer candidate balls).
    """
    if n_spheres < 1:
        raise ValueError(f"fit_link_spheres: n_spheres must be >= 1, got {n_spheres}")
    max_k = n_spheres if max_spheres is None else int(max_spheres)
    if max_k < n_spheres:
        raise ValueError(f"fit_link_spheres: max_spheres={max_spheres} < n_spheres={n_spheres}")
    if mesh is None or len(mesh.faces) == 0:
        raise ValueError("fit_link_spheres: empty mesh")
    inflate = tol_m if max_inflate_m is None else float(max_inflate_m)
    q = query if query is not None else MeshQuery(mesh)
    r_min = max(1e-4, 0.01 * float(np.min(q.mesh.extents)))
    c, r = _candidates(q, rng, r_min)
    if len(c) == 0:
        raise ValueError("fit_link_spheres: no interior candidate centre found in the mesh")
    samples, _ = sample_surface(q.mesh, _N_FIT_SAMPLES, rng)
    holdout, _ = sample_surface(q.mesh, _N_HOLDOUT_SAMPLES, rng)  # unbiased coverage checks

    dist = _distance_matrix(samples, c)
    goal = coverage_target + _COVERAGE_MARGIN

    def held_out(cover: _Cover) -> float:
        idx = cover.chosen
        return float((union_gap(holdout, c[idx], r[idx]) <= tol_m).mean())

    def run(cost: np.ndarray, penalty: np.ndarray) -> _Cover:
        cover = _Cover(cost, penalty)
        for _ in range(n_spheres):
            if not cover.add():
                break
        cover.refine(_REFINE_PASSES, keep_coverage=goal)
        return cover

    # phase A: inscribed balls only (no overshoot at all)
    best = run(_gap_cost(dist, r, tol_m), np.zeros(len(c)))
    best_cov = held_out(best)
    if best_cov < goal and inflate > 0.0:
        # phase B: also balls inflated by up to `inflate` (each reaches at most that far outside);
        # inflation has a price per ball, lowered step by step until the coverage goal is met
        n_base = min(len(c), _MAX_CANDIDATES // len(_INFLATE_LEVELS))
        base = np.union1d(rng.permutation(len(c))[:n_base], best.chosen)
        levels = np.asarray(_INFLATE_LEVELS) * inflate
        c = np.concatenate([c[base]] * len(levels))
        infl = np.repeat(levels, len(base))
        r = np.concatenate([r[base]] * len(levels)) + infl
        cost = _gap_cost(np.concatenate([dist[:, base]] * len(levels), axis=1), r, tol_m)
        # phase A's choice, re-indexed into the new candidate list (inflation level 0)
        pos = np.searchsorted(base, best.chosen)
        best = _Cover(cost, np.zeros(len(c)))
        best.chosen = [int(j) for j in pos]
        for price in _INFLATE_PRICES:
            cover = run(cost, price * len(samples) * infl / tol_m)
            cov = held_out(cover)
            if cov > best_cov:
                best, best_cov = cover, cov
            if best_cov >= goal:
                break
    # growth
    while best_cov < goal and len(best.chosen) < max_k:
        if not best.add():
            break
        best.refine(1, keep_coverage=goal)
        best_cov = held_out(best)
    idx = np.asarray(best.chosen, dtype=int)
    return c[idx].astype(np.float64), r[idx].astype(np.float64)


# ----------------------------------------------------------------------------------------------
# metrics
# ----------------------------------------------------------------------------------------------


def sphere_fit_metrics(
    mesh: trimesh.Trimesh,
    centers: np.ndarray,
    radii: np.ndarray,
    rng: np.random.Generator,
    n_samples: int = 4096,
    tol_m: float = TOL_M,
    *,
    query: MeshQuery | None = None,
) -> dict[str, float]:
    """Coverage and overshoot of balls (K, 3), (K,) against a link mesh (definitions: module doc).

    Returns ``{"coverage", "overshoot_p95_m", "overshoot_max_m"}``. With no ball the coverage is
    0 and the overshoots are 0. ``query`` may pass a prebuilt :class:`MeshQuery` of ``mesh``.
    """
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if len(c) != len(r):
        raise ValueError(f"sphere_fit_metrics: {len(c)} centres but {len(r)} radii")
    q = query if query is not None else MeshQuery(mesh)
    samples, _ = sample_surface(q.mesh, n_samples, rng)
    coverage = float((union_gap(samples, c, r) <= tol_m).mean()) if len(c) else 0.0
    if len(c) == 0:
        return {"coverage": coverage, "overshoot_p95_m": 0.0, "overshoot_max_m": 0.0}
    dirs = _fibonacci_sphere(_POINTS_PER_SPHERE)
    rot = _random_rotations(len(c), rng)
    pts = c[:, None, :] + r[:, None, None] * np.einsum("kij,nj->kni", rot, dirs)
    dist, inside, _ = q.query(pts.reshape(-1, 3))
    over = np.where(inside, 0.0, dist)
    return {
        "coverage": coverage,
        "overshoot_p95_m": float(np.percentile(over, 95)),
        "overshoot_max_m": float(over.max()),
    }


# ----------------------------------------------------------------------------------------------
# whole hand
# ----------------------------------------------------------------------------------------------

SPHERE_COLUMNS = ["link", "sphere_index", "center_x_m", "center_y_m", "center_z_m", "radius_m"]
REPORT_COLUMNS = [
    "link",
    "n_spheres",
    "coverage",
    "overshoot_p95_m",
    "overshoot_max_m",
    "meets_target",
]


def fit_hand_spheres(
    link_meshes: Mapping[str, trimesh.Trimesh | None],
    n_per_link: int | Mapping[str, int],
    rng: np.random.Generator,
    max_per_link: int | Mapping[str, int] | None = None,
    tol_m: float = TOL_M,
    coverage_target: float = COVERAGE_TARGET,
    n_samples: int = 4096,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fit spheres to every link mesh (link frames) and report the fit quality.

    Args:
        link_meshes: link name -> mesh in that link's frame (None or empty: no spheres).
        n_per_link: spheres per link, one number or per link (missing links: error).
        rng: source of every random choice; links are processed in the mapping's order.
        max_per_link: growth limit (see :func:`fit_link_spheres`), one number or per link.
        tol_m: coverage tolerance, and the overshoot target.
        coverage_target: coverage to reach (growing up to ``max_per_link``), and the report's target.
        n_samples: surface samples used to measure coverage and overshoot.

    Returns:
        spheres: columns ``SPHERE_COLUMNS`` (link frame, metres), one row per sphere.
        report: columns ``REPORT_COLUMNS``, one row per link; ``meets_target`` is
        ``coverage >= 0.95 and overshoot_p95_m <= 0.003``; empty links have ``n_spheres == 0``,
        NaN metrics and ``meets_target == False``.
    """

    def per_link(v, name, what):
        if v is None or isinstance(v, (int, np.integer)):
            return v
        if name not in v:
            raise ValueError(f"fit_hand_spheres: {what} has no entry for link {name!r}")
        return int(v[name])

    sphere_rows: list[dict] = []
    report_rows: list[dict] = []
    for name, mesh in link_meshes.items():
        n = per_link(n_per_link, name, "n_per_link")
        mx = per_link(max_per_link, name, "max_per_link")
        if mesh is None or len(mesh.faces) == 0 or n == 0:
            report_rows.append(
                dict(
                    link=name,
                    n_spheres=0,
                    coverage=np.nan,
                    overshoot_p95_m=np.nan,
                    overshoot_max_m=np.nan,
                    meets_target=False,
                )
            )
            continue
        # one query structure per link for the fit and its metrics (deterministic: the same as
        # building it twice, at half the cost; its winding-number set-up is most of a fit)
        query = MeshQuery(mesh)
        centers, radii = fit_link_spheres(
            mesh, n, rng, max_spheres=None if mx is None else max(mx, n), tol_m=tol_m,
            coverage_target=coverage_target, query=query,
        )
        met = sphere_fit_metrics(mesh, centers, radii, rng, n_samples=n_samples, tol_m=tol_m, query=query)
        for k, (cc, rr) in enumerate(zip(centers, radii)):
            sphere_rows.append(
                dict(
                    link=name,
                    sphere_index=k,
                    center_x_m=float(cc[0]),
                    center_y_m=float(cc[1]),
                    center_z_m=float(cc[2]),
                    radius_m=float(rr),
                )
            )
        report_rows.append(
            dict(
                link=name,
                n_spheres=len(radii),
                **met,
                meets_target=bool(
                    met["coverage"] >= coverage_target
                    and met["overshoot_p95_m"] <= tol_m
                ),
            )
        )
    spheres = pd.DataFrame(sphere_rows, columns=SPHERE_COLUMNS)
    spheres = spheres.astype({"link": str, "sphere_index": "int64"})
    report = pd.DataFrame(report_rows, columns=REPORT_COLUMNS)
    report = report.astype({"link": str, "n_spheres": "int64", "meets_target": bool})
    return spheres, report
