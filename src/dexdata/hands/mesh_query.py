"""Inside/outside and distance queries against a link mesh (warp, CPU): closest points with a
generalised-winding-number inside test, and ray casts. The solid the sphere fitting
(:mod:`dexdata.hands.spheres`) and the contact candidates (:mod:`dexdata.hands.contacts`) measure
against: the cleaned mesh, or its convex hull when the winding number finds no interior
(:attr:`MeshQuery.source`). Link frame, metres.
"""

from __future__ import annotations

import logging

import numpy as np
import trimesh
import warp as wp

log = logging.getLogger(__name__)


_INTERNAL_PROBE_M = 3.0e-4  # probe offset for faces buried inside the solid


_FAR_M = 1.0e3  # "no limit" for closest-point queries (metres)


@wp.kernel
def _query_points_kernel(
    mesh_id: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    max_dist: float,
    dist: wp.array(dtype=float),
    inside: wp.array(dtype=wp.int32),
    closest: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    p = points[i]
    # sign < 0  <=>  winding number > threshold
    q_pos = wp.mesh_query_point_sign_winding_number(mesh_id, p, max_dist, 2.0, 0.5)
    q_neg = wp.mesh_query_point_sign_winding_number(mesh_id, p, max_dist, 2.0, -0.5)
    ins = int(0)
    if q_pos.sign < 0.0 or q_neg.sign >= 0.0:  # w > 0.5 or w <= -0.5
        ins = int(1)
    inside[i] = ins
    if q_pos.result:
        cp = wp.mesh_eval_position(mesh_id, q_pos.face, q_pos.u, q_pos.v)
        closest[i] = cp
        dist[i] = wp.length(cp - p)
    else:
        closest[i] = p
        dist[i] = max_dist


@wp.kernel
def _winding_above_kernel(
    mesh_id: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    threshold: float,
    above: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    q = wp.mesh_query_point_sign_winding_number(mesh_id, points[i], 1.0e3, 2.0, threshold)
    above[i] = wp.where(q.sign < 0.0, 1, 0)


@wp.kernel
def _ray_kernel(
    mesh_id: wp.uint64,
    origins: wp.array(dtype=wp.vec3),
    dirs: wp.array(dtype=wp.vec3),
    max_t: float,
    t_out: wp.array(dtype=float),
):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh_id, origins[i], dirs[i], max_t)
    if q.result:
        t_out[i] = q.t
    else:
        t_out[i] = -1.0


def _clean_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Merged vertices, no degenerate/duplicate faces, consistent winding (outward if possible)."""
    m = trimesh.Trimesh(
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        faces=np.asarray(mesh.faces, dtype=np.int64),
        process=True,
        validate=False,
    )
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        return m
    try:
        trimesh.repair.fix_normals(m, multibody=True)
    except Exception as exc:  # pragma: no cover - repair is best effort
        log.debug("fix_normals failed: %s", exc)
    return m


class MeshQuery:
    """Closest-point, inside and ray queries on a (possibly non-watertight) link mesh.

    Args:
        mesh: link mesh, link frame, metres. Must have at least one non-degenerate face.
        allow_hull_fallback: when the winding-number solid is (almost) empty, use the convex hull.

    Attributes:
        mesh: the cleaned mesh the queries run on (the convex hull after a fallback).
        source: ``"mesh"`` or ``"convex_hull"``.
    """

    def __init__(self, mesh: trimesh.Trimesh, *, allow_hull_fallback: bool = True):
        cleaned = _clean_mesh(mesh)
        if len(cleaned.faces) == 0:
            raise ValueError("MeshQuery: the mesh has no non-degenerate face")
        self.source = "mesh"
        self._build(cleaned)
        self._drop_internal_faces()
        if allow_hull_fallback and self._solid_fraction() < 0.05:
            hull = cleaned.convex_hull
            if len(hull.faces) == 0 or hull.volume <= 0.0:
                raise ValueError("MeshQuery: mesh has no interior and a flat convex hull")
            log.info("mesh has no usable interior (winding number); using its convex hull")
            self.source = "convex_hull"
            self._build(_clean_mesh(hull))

    # -- construction -------------------------------------------------------------------------
    def _build(self, m: trimesh.Trimesh) -> None:
        self.mesh = m
        self._offset = m.bounds.mean(axis=0)  # centre before float32 conversion
        pts = (np.asarray(m.vertices) - self._offset).astype(np.float32)
        self._wp_points = wp.array(pts, dtype=wp.vec3, device="cpu")
        self._wp_indices = wp.array(
            np.asarray(m.faces, dtype=np.int32).ravel(), dtype=wp.int32, device="cpu"
        )
        self._wp_mesh = wp.Mesh(
            points=self._wp_points, indices=self._wp_indices, support_winding_number=True
        )

    def _drop_internal_faces(self) -> None:
        """Remove faces buried in the solid (solid on both sides), e.g. inner parts of a visual
        mesh, so that radii and coverage refer to the outer surface only."""
        m = self.mesh
        ctr = np.asarray(m.triangles_center)
        nrm = np.asarray(m.face_normals)
        probe = _INTERNAL_PROBE_M
        _, out_in, _ = self.query(ctr + probe * nrm)
        _, in_in, _ = self.query(ctr - probe * nrm)
        internal = out_in & in_in
        area = np.asarray(m.area_faces)
        if internal.any() and area[internal].sum() > 0.01 * area.sum() and not internal.all():
            keep = trimesh.Trimesh(m.vertices, m.faces[~internal], process=False)
            keep.remove_unreferenced_vertices()
            log.debug("dropping %d internal faces of %d", int(internal.sum()), len(m.faces))
            self._build(keep)

    def _winding_above(self, points: np.ndarray, threshold: float) -> np.ndarray:
        n = len(points)
        out = wp.zeros(n, dtype=wp.int32, device="cpu")
        wp_p = wp.array((points - self._offset).astype(np.float32), dtype=wp.vec3, device="cpu")
        wp.launch(
            _winding_above_kernel,
            dim=n,
            inputs=[self._wp_mesh.id, wp_p, float(threshold), out],
            device="cpu",
        )
        return out.numpy().astype(bool)

    def _solid_fraction(self) -> float:
        """Share of the convex hull that is clearly solid; 0 for open sheets.

        Estimated on a fixed grid over the bounding box. A closed (or nearly closed) surface has
        a winding number near 0 or +-1 almost everywhere; an open sheet has a smoothly varying
        one: when most grid points with ``|w| > 0.2`` have ``|w| < 0.8`` the mesh is a sheet.
        """
        grid = bbox_grid(self.mesh.bounds, 1500)
        w = {t: self._winding_above(grid, t) for t in (-0.8, -0.5, -0.2, 0.2, 0.5, 0.8)}
        inside = w[0.5] | ~w[-0.5]
        some = w[0.2] | ~w[-0.2]
        clear = w[0.8] | ~w[-0.8]
        if some.sum() == 0 or clear.sum() < 0.5 * some.sum():
            return 0.0
        try:
            hull_vol = float(self.mesh.convex_hull.volume)
        except Exception:  # pragma: no cover
            hull_vol = 0.0
        box_vol = float(np.prod(np.maximum(self.mesh.extents, 1e-12)))
        if hull_vol <= 0.0:
            return 0.0
        return float(inside.mean()) * box_vol / hull_vol

    # -- queries ------------------------------------------------------------------------------
    def query(self, points_link: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unsigned distance (N,), inside flag (N,) bool and closest surface point (N, 3)."""
        p = np.asarray(points_link, dtype=np.float64).reshape(-1, 3)
        n = len(p)
        if n == 0:
            return np.zeros(0), np.zeros(0, dtype=bool), np.zeros((0, 3))
        wp_p = wp.array((p - self._offset).astype(np.float32), dtype=wp.vec3, device="cpu")
        dist = wp.zeros(n, dtype=float, device="cpu")
        inside = wp.zeros(n, dtype=wp.int32, device="cpu")
        closest = wp.zeros(n, dtype=wp.vec3, device="cpu")
        wp.launch(
            _query_points_kernel,
            dim=n,
            inputs=[self._wp_mesh.id, wp_p, float(_FAR_M), dist, inside, closest],
            device="cpu",
        )
        return (
            dist.numpy().astype(np.float64),
            inside.numpy().astype(bool),
            closest.numpy().astype(np.float64) + self._offset,
        )

    def signed_distance(self, points_link: np.ndarray) -> np.ndarray:
        """Signed distance (N,), negative inside."""
        d, ins, _ = self.query(points_link)
        return np.where(ins, -d, d)

    def ray_hit(self, origins_link: np.ndarray, dirs_link: np.ndarray, max_t_m: float) -> np.ndarray:
        """Distance (N,) along unit ``dirs_link`` to the first hit, ``nan`` on a miss."""
        o = np.asarray(origins_link, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(dirs_link, dtype=np.float64).reshape(-1, 3)
        n = len(o)
        if n == 0:
            return np.zeros(0)
        d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        t = wp.zeros(n, dtype=float, device="cpu")
        wp.launch(
            _ray_kernel,
            dim=n,
            inputs=[
                self._wp_mesh.id,
                wp.array((o - self._offset).astype(np.float32), dtype=wp.vec3, device="cpu"),
                wp.array(d.astype(np.float32), dtype=wp.vec3, device="cpu"),
                float(max_t_m),
                t,
            ],
            device="cpu",
        )
        out = t.numpy().astype(np.float64)
        out[out < 0.0] = np.nan
        return out


def bbox_grid(bounds: np.ndarray, n_target: int) -> np.ndarray:
    """Cell centres (M, 3) of a regular grid of about ``n_target`` cells over ``bounds`` (2, 3)."""
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    ext = np.maximum(hi - lo, 1e-9)
    h = (np.prod(ext) / n_target) ** (1.0 / 3.0)
    counts = np.clip(np.round(ext / h).astype(int), 3, 200)
    axes = [lo[i] + (np.arange(counts[i]) + 0.5) * ext[i] / counts[i] for i in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
