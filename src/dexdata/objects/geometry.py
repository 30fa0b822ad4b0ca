"""Local mesh repairs and geometry checks used by :func:`dexdata.objects.repair.repair_mesh`.

Each function changes as little as it can and says how much it changed, so the repair report (and
the objects table) records every change:

- :func:`collapse_degenerate_faces`: a zero-area face is collapsed, not deleted, so a closed mesh
  stays closed: a face with two (nearly) coincident corners loses that edge (the corners are merged,
  which also removes its neighbour across the edge); a sliver whose third corner lies on its longest
  edge is removed by splitting its neighbour across that edge at the corner;
- :func:`repair_non_manifold`: at edges shared by more than two faces, the surface is cut into
  patches; open patches (fins, flaps, stray sheets) hanging off a closed one are dropped, and closed
  patches that only touch along such edges are given their own vertices there. What stays is never
  thickened into a solid;
- :func:`count_bodies`: how many physically separate bodies a mesh holds (face-connected parts that
  touch, overlap or nest count as one);
- :func:`min_thickness`: the smallest extent of the oriented bounding box.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage

__all__ = ["collapse_degenerate_faces", "repair_non_manifold", "count_bodies", "min_thickness",
           "face_flips", "boundary_edge_count", "surface_points", "surface_voxels"]

# at most this many slivers are collapsed one by one; any left after that are dropped
_MAX_COLLAPSES = 2000


def _heights(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Smallest altitude of each triangle (F,): 2 * area / longest edge."""
    tri = v[f]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    longest = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2).max(axis=1)
    return np.where(longest > 0, area2 / np.maximum(longest, 1e-300), 0.0)


def collapse_degenerate_faces(mesh: trimesh.Trimesh, height: float) -> tuple[trimesh.Trimesh, int, int]:
    """Remove the faces whose smallest altitude is below ``height`` without opening the surface.

    Returns:
        (mesh, collapsed, merged): the new mesh (unreferenced vertices kept), how many degenerate
        faces were collapsed (edge collapse or sliver split) and how many vertex pairs were merged.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).copy()
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    faces = faces[~repeated]  # a face with a repeated corner is no face; dropping it keeps the rest
    collapsed = int(repeated.sum())
    merged = 0
    for _ in range(_MAX_COLLAPSES):
        bad = np.flatnonzero(_heights(v, faces) < height)
        if len(bad) == 0:
            break
        fi = int(bad[0])
        a, b, c = faces[fi]
        corners = np.array([a, b, c])
        lengths = np.linalg.norm(v[np.roll(corners, -1)] - v[corners], axis=1)  # ab, bc, ca
        if lengths.min() < height:
            # two corners (nearly) coincide: collapse the short edge, i.e. merge its two vertices
            k = int(np.argmin(lengths))
            keep, gone = corners[k], corners[(k + 1) % 3]
            faces[faces == gone] = keep
            merged += 1
        else:
            # a sliver: the corner opposite the longest edge p->q lies on it; split the neighbour
            # across that edge (q->p->s) at the corner r into q->r->s and r->p->s
            k = int(np.argmax(lengths))
            p, q, r = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
            nxt = np.roll(faces, -1, axis=1)
            hit = np.flatnonzero(((faces == q) & (nxt == p)).any(axis=1))
            hit = hit[hit != fi]
            if len(hit) == 1:
                g = faces[hit[0]]
                j = int(np.flatnonzero(g == q)[0])
                s = g[(j + 2) % 3]
                faces[hit[0]] = (q, r, s)
                faces = np.vstack([faces, [[r, p, s]]])
        faces = np.delete(faces, fi, axis=0)
        rep = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
        faces = faces[~rep]
        collapsed += 1
    out = trimesh.Trimesh(vertices=v, faces=faces, process=False)
    return out, collapsed, merged


def _edge_groups(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(edge id of each face side (3F,), face of each side (3F,), uses of each edge (E,))."""
    sides = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    _, inverse, counts = np.unique(sides, axis=0, return_inverse=True, return_counts=True)
    return inverse.reshape(-1), np.repeat(np.arange(len(faces)), 3), counts


def boundary_edge_count(mesh: trimesh.Trimesh) -> int:
    """Edges used by one face only (holes' rims)."""
    _, _, counts = _edge_groups(np.asarray(mesh.faces))
    return int((counts == 1).sum())


def repair_non_manifold(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, dict[str, int]]:
    """Cut the surface at its non-manifold edges, drop open patches that hang off closed ones and
    unweld closed patches that only touch there (see the module docstring).

    Returns:
        (mesh, info) with info keys ``nonmanifold_edges`` (edges with more than two faces found),
        ``nonmanifold_faces_dropped`` (faces of open patches dropped), ``nonmanifold_edges_left``
        (non-manifold edges still there: 0 when repaired; not 0 when no patch is closed, or when
        the open patches have more area than the closed ones: then they are the object, not fins).
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    edge_of_side, face_of_side, counts = _edge_groups(faces)
    n_bad = int((counts > 2).sum())
    info = {"nonmanifold_edges": n_bad, "nonmanifold_faces_dropped": 0, "nonmanifold_edges_left": n_bad}
    if n_bad == 0:
        return mesh, info
    # patches: faces joined across edges with exactly two faces
    manifold_side = counts[edge_of_side] == 2
    order = np.argsort(edge_of_side[manifold_side], kind="stable")
    pairs = face_of_side[manifold_side][order].reshape(-1, 2)
    labels = trimesh.graph.connected_component_labels(pairs, node_count=len(faces))
    closed = np.zeros(labels.max() + 1, dtype=bool)
    for lab in range(len(closed)):
        sides = np.flatnonzero(labels[face_of_side] == lab)
        _, c = np.unique(edge_of_side[sides], return_counts=True)
        closed[lab] = bool((c == 2).all())
    keep = closed[labels]
    area = np.asarray(mesh.area_faces)
    if not closed.any() or area[~keep].sum() > area[keep].sum():
        return mesh, info  # nothing closed to keep, or the open part is the object: not a fin
    info["nonmanifold_faces_dropped"] = int((~keep).sum())
    # every closed patch gets its own copy of its vertices: touching patches no longer share edges
    verts = np.asarray(mesh.vertices)
    new_v, new_f = [], []
    offset = 0
    for lab in np.flatnonzero(closed):
        f = faces[labels == lab]
        used, inv = np.unique(f, return_inverse=True)
        new_v.append(verts[used])
        new_f.append(inv.reshape(-1, 3) + offset)
        offset += len(used)
    out = trimesh.Trimesh(vertices=np.vstack(new_v), faces=np.vstack(new_f), process=False)
    _, _, c = _edge_groups(np.asarray(out.faces))
    info["nonmanifold_edges_left"] = int((c > 2).sum())
    return out, info


def surface_points(triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Points covering every triangle (T, 3, 3) with spacing <= ``spacing`` along each edge.

    Deterministic (barycentric grids, no sampling RNG). Returns (N, 3).
    """
    edges = np.stack(
        [
            np.linalg.norm(triangles[:, 1] - triangles[:, 0], axis=1),
            np.linalg.norm(triangles[:, 2] - triangles[:, 1], axis=1),
            np.linalg.norm(triangles[:, 0] - triangles[:, 2], axis=1),
        ],
        axis=1,
    ).max(axis=1)
    n_div = np.maximum(1, np.ceil(edges / spacing)).astype(np.int64)
    out = []
    for n in np.unique(n_div):
        tri = triangles[n_div == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        a = i[keep] / n
        b = j[keep] / n
        w = np.stack([1.0 - a - b, a, b], axis=1)  # (P, 3)
        out.append(np.einsum("pk,tkd->tpd", w, tri).reshape(-1, 3))
    return np.concatenate(out, axis=0)


def surface_voxels(mesh: trimesh.Trimesh, pitch: float, pad: int) -> tuple[np.ndarray, np.ndarray]:
    """(occupancy grid of the surface at ``pitch`` with ``pad`` empty voxels around it, grid origin)."""
    lo = mesh.vertices.min(axis=0) - pad * pitch
    hi = mesh.vertices.max(axis=0) + pad * pitch
    shape = np.ceil((hi - lo) / pitch).astype(np.int64) + 1
    points = surface_points(mesh.triangles, 0.5 * pitch)
    idx = np.clip(np.floor((points - lo) / pitch + 0.5).astype(np.int64), 0, shape - 1)
    shell = np.zeros(tuple(shape), dtype=bool)
    shell[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return shell, lo


def count_bodies(mesh: trimesh.Trimesh, pitch: float) -> int:
    """Physically separate bodies: the face-connected parts grouped where they touch, overlap or
    nest (their filled voxelisations at ``pitch``, in mesh units, connect); parts closer than about
    one voxel count as touching."""
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    if labels.max() == 0:
        return 1
    shell, _ = surface_voxels(mesh, pitch, pad=2)
    solid = ndimage.binary_fill_holes(shell)
    _, n = ndimage.label(solid, structure=np.ones((3, 3, 3), dtype=bool))
    return int(max(n, 1))


def min_thickness(mesh: trimesh.Trimesh) -> float:
    """Smallest extent of the oriented bounding box (mesh units): how thin the whole object is
    across its thinnest direction (a plate's thickness, a rod's diameter)."""
    return float(np.min(mesh.bounding_box_oriented.primitive.extents))


def face_flips(before: np.ndarray, after: np.ndarray) -> int:
    """How many faces (same rows, same corners) had their winding reversed between two face arrays."""
    if before.shape != after.shape:
        return 0

    def parity(f: np.ndarray) -> np.ndarray:
        return ((f[:, 0] > f[:, 1]).astype(int) + (f[:, 0] > f[:, 2]) + (f[:, 1] > f[:, 2])) % 2

    return int((parity(before) != parity(after)).sum())
