"""Signed distances from object points to a posed hand's collision geometry; max penetration depth.

The hand's collision geometry is every collision geom of every link (boxes, spheres, capsules,
cylinders and meshes of the :class:`~dexdata.hands.model.HandModel`), posed by the torch FK.
For a point ``p`` and one geom, the signed distance ``s`` is **positive inside** (the penetration
depth: distance to the geom's surface) and negative outside (minus the distance to the surface).
Primitives are exact (analytic); meshes use trimesh's closest point for the magnitude and

* ``mesh.contains`` (ray parity) for the sign when the mesh is watertight,
* otherwise the side of the closest triangle (``dot(p - closest, face_normal) < 0`` is inside),
  which tolerates the small holes of non-watertight hand meshes.

A link's value is the max over its geoms (geoms of a link may overlap). Points farther than
``margin_m`` outside a geom's bounding box are not evaluated (they get ``-inf``), which keeps the
cost to the few points near each link.

Max penetration depth (DexGraspNet benchmark, "from the object point cloud to the hand meshes"):
``max(0, max over object surface points and links of s)`` in metres, with the object's surface
point cloud (``points_path``, 1024 points by default, times the scale, in the world frame). It is
0 when no point is inside the hand. Summaries report it in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import geom_mesh


@dataclass(frozen=True)
class GeomShape:
    """One collision geom in its link frame."""
    link_index: int
    kind: str  # box | sphere | capsule | cylinder | mesh
    origin_link: np.ndarray  # (4, 4) geom frame in the link frame
    half_extents_m: np.ndarray | None = None
    radius_m: float = 0.0
    half_length_m: float = 0.0
    mesh: object | None = None  # trimesh.Trimesh in the geom frame (mesh geoms)
    aabb_min: np.ndarray | None = None  # (3,) bounds in the geom frame
    aabb_max: np.ndarray | None = None


class HandGeometry:
    """The collision geoms of a hand, prepared once, and its FK.

    Args:
        model: the hand model; device: torch device for the FK.
    """
    def __init__(self, model, device: str | torch.device = "cpu"):
        self.model = model
        self.kin = HandKinematics(model, device=device, dtype=torch.float64)
        self.link_names = self.kin.link_names
        self.shapes: list[GeomShape] = []
        for li, name in enumerate(self.link_names):
            for g in model.links[name].geoms:
                origin = np.asarray(g.origin_link, dtype=np.float64)
                if g.kind == "box":
                    h = np.asarray(g.half_extents_m, np.float64)
                    self.shapes.append(GeomShape(li, "box", origin, half_extents_m=h, aabb_min=-h, aabb_max=h))
                elif g.kind == "sphere":
                    r = float(g.radius_m)
                    self.shapes.append(GeomShape(li, "sphere", origin, radius_m=r,
                                                 aabb_min=-np.full(3, r), aabb_max=np.full(3, r)))
                elif g.kind in ("capsule", "cylinder"):
                    r, hl = float(g.radius_m), float(g.length_m) / 2.0
                    ext = np.array([r, r, hl + (r if g.kind == "capsule" else 0.0)])
                    self.shapes.append(GeomShape(li, g.kind, origin, radius_m=r, half_length_m=hl,
                                                 aabb_min=-ext, aabb_max=ext))
                elif g.kind == "mesh":
                    # geom_mesh applies the geom origin: undo it so the mesh is in the geom frame
                    mesh = geom_mesh(g)
                    mesh.apply_transform(np.linalg.inv(origin))
                    if len(mesh.faces) == 0:
                        continue
                    self.shapes.append(GeomShape(li, "mesh", origin, mesh=mesh,
                                                 aabb_min=mesh.bounds[0], aabb_max=mesh.bounds[1]))
                else:
                    raise ValueError(f"link {name!r}: unknown geom kind {g.kind!r}")

    def link_poses(self, q_actuated: np.ndarray, root_world: np.ndarray) -> np.ndarray:
        """(L, 4, 4) link poses in the world for one configuration (A,) and root pose (4, 4)."""
        root = torch.as_tensor(np.asarray(root_world, np.float64))
        q = torch.as_tensor(np.asarray(q_actuated, np.float64).reshape(1, -1))
        if q.shape[1] != self.kin.num_actuated:
            raise ValueError(f"expected {self.kin.num_actuated} joint values, got {q.shape[1]}")
        with torch.no_grad():
            poses = self.kin.link_poses(q, root[None, :3, 3], root[None, :3, :3])[0]
        return poses.cpu().numpy()

    def signed_distances(self, link_poses_world: np.ndarray, points_world: np.ndarray,
                         margin_m: float = 0.0) -> np.ndarray:
        """(L, N) signed distance of each point to each link (positive inside) [m].

        Points more than ``margin_m`` outside a geom's bounding box are skipped for that geom;
        entries no geom evaluated are ``-inf``.
        """
        pts = np.asarray(points_world, np.float64).reshape(-1, 3)
        out = np.full((len(self.link_names), len(pts)), -np.inf)
        for s in self.shapes:
            pose = link_poses_world[s.link_index] @ s.origin_link
            local = (pts - pose[:3, 3]) @ pose[:3, :3]  # world -> geom frame
            near = np.all((local >= s.aabb_min - margin_m) & (local <= s.aabb_max + margin_m), axis=1)
            if not near.any():
                continue
            idx = np.nonzero(near)[0]
            d = _signed_distance(s, local[idx])
            out[s.link_index, idx] = np.maximum(out[s.link_index, idx], d)
        return out


def _signed_distance(s: GeomShape, p: np.ndarray) -> np.ndarray:
    """(M,) signed distance (positive inside) of geom-frame points (M, 3) to one geom."""
    if s.kind == "sphere":
        return s.radius_m - np.linalg.norm(p, axis=1)
    if s.kind == "box":
        q = np.abs(p) - s.half_extents_m
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return -(outside + inside)
    if s.kind == "capsule":
        z = np.clip(p[:, 2], -s.half_length_m, s.half_length_m)
        axis_pt = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
        return s.radius_m - np.linalg.norm(p - axis_pt, axis=1)
    if s.kind == "cylinder":
        dr = np.linalg.norm(p[:, :2], axis=1) - s.radius_m
        dz = np.abs(p[:, 2]) - s.half_length_m
        q = np.stack([dr, dz], axis=1)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return -(outside + inside)
    mesh = s.mesh
    closest, dist, tri = mesh.nearest.on_surface(p)
    if mesh.is_watertight:
        inside = mesh.contains(p)
    else:
        inside = np.einsum("ij,ij->i", p - closest, mesh.face_normals[tri]) < 0.0
    return np.where(inside, dist, -dist)


def max_penetration_m(geometry: HandGeometry, link_poses_world: np.ndarray, object_points_world: np.ndarray) -> float:
    """Max depth [m] of the object points (N, 3) inside the posed hand; 0 when none is inside."""
    sd = geometry.signed_distances(link_poses_world, object_points_world, margin_m=0.0)
    if sd.size == 0:
        return 0.0
    return float(max(0.0, np.max(sd)))
