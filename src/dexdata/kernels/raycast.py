"""Closest-hit ray casts against a few rigid triangle meshes, with warp's mesh queries: a depth
camera without a renderer (the benchmark environments' object point cloud, :mod:`dexdata.envs.camera`).

Each part is one ``wp.Mesh`` in its own frame, built once (:class:`RayCaster`); a cast takes the
parts' world poses, so a moving object (a lifted body, an opening lid) costs no mesh rebuild. The
kernel (:func:`closest_hit`) runs one thread per ray: it moves the ray into each part's frame (the
poses' rigid inverses, 4 x 4 matrices computed in numpy for the whole cast; a rigid transform keeps lengths, so the hit distance is the same in both frames), asks
``wp.mesh_query_ray`` for the nearest hit closer than the best so far, and keeps the nearest over
the parts. Outputs: the hit distance along the unit ray [m] (``inf``: no hit within ``max_t_m``),
the hit face's unit normal in the world frame (the mesh's winding: outward for the repaired,
consistently wound meshes the asset stage writes) and the index of the part hit first (-1: none),
so that a caller casting against an object and its occluders together (the camera: the object and
the hand's links) keeps only the rays whose first hit is the object. A cast may name a subset of
the parts (:meth:`RayCaster.cast_parts`), in the order their indices are reported.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import warp as wp


@wp.kernel
def closest_hit(mesh_ids: wp.array(dtype=wp.uint64), world_to_part: wp.array(dtype=wp.mat44),
                part_to_world: wp.array(dtype=wp.mat44), origins_world: wp.array(dtype=wp.vec3),
                directions_world: wp.array(dtype=wp.vec3), max_t: float, t_out: wp.array(dtype=float),
                normal_out: wp.array(dtype=wp.vec3), part_out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    origin = origins_world[i]
    direction = directions_world[i]
    best = max_t
    hit = int(-1)
    normal = wp.vec3(0.0, 0.0, 0.0)
    for k in range(mesh_ids.shape[0]):
        xf = world_to_part[k]
        q = wp.mesh_query_ray(mesh_ids[k], wp.transform_point(xf, origin), wp.transform_vector(xf, direction), best)
        if q.result:
            best = q.t
            hit = k
            normal = wp.normalize(wp.transform_vector(part_to_world[k], q.normal))
    if hit >= 0:
        t_out[i] = best
    else:
        t_out[i] = wp.inf
    normal_out[i] = normal
    part_out[i] = hit


def rigid_inverse(poses: np.ndarray) -> np.ndarray:
    """(K, 4, 4) inverses of rigid transforms ``poses`` (K, 4, 4): [R^T, -R^T t]."""
    rot_t = np.transpose(poses[:, :3, :3], (0, 2, 1))
    out = np.zeros_like(poses)
    out[:, :3, :3] = rot_t
    out[:, :3, 3] = -np.einsum("kij,kj->ki", rot_t, poses[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


class RayCaster:
    """Closest hits of rays against named rigid parts.

    Args:
        parts: part name -> ``(vertices (V, 3) [m] in the part frame, faces (F, 3) int)``.
        device: warp device (``"cpu"`` runs anywhere).
    """

    def __init__(self, parts: Mapping[str, tuple[np.ndarray, np.ndarray]], device: str = "cpu"):
        if not parts:
            raise ValueError("RayCaster: no parts to cast rays against")
        self.device = device
        self.names = list(parts)
        self._meshes = []
        for name in self.names:
            verts, faces = parts[name]
            verts = np.ascontiguousarray(verts, np.float32)
            faces = np.ascontiguousarray(faces, np.int32).reshape(-1)
            if verts.ndim != 2 or verts.shape[1] != 3 or not len(faces):
                raise ValueError(f"RayCaster: part {name!r} has vertices of shape {verts.shape} and {len(faces) // 3} "
                                 f"faces; expected (V, 3) vertices and at least one face")
            self._meshes.append(wp.Mesh(points=wp.array(verts, dtype=wp.vec3, device=device),
                                        indices=wp.array(faces, dtype=wp.int32, device=device)))
        self._index = {name: k for k, name in enumerate(self.names)}

    def cast(self, part_poses_world: Mapping[str, np.ndarray], origins_world: np.ndarray,
             directions_world: np.ndarray, max_t_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(t (R,) [m], inf where no hit; normals (R, 3) world) of unit rays ``origins_world`` +
        t ``directions_world`` (R, 3), the parts at ``part_poses_world`` (name -> (4, 4))."""
        t, normals, _ = self.cast_parts(part_poses_world, origins_world, directions_world, max_t_m)
        return t, normals

    def cast_parts(self, part_poses_world: Mapping[str, np.ndarray], origins_world: np.ndarray,
                   directions_world: np.ndarray, max_t_m: float,
                   names: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`cast` against the parts ``names`` (None: every part, in construction order), and
        per ray the index into ``names`` of the part hit first ((R,) int32, -1: no hit)."""
        names = self.names if names is None else list(names)
        unknown = [n for n in names if n not in self._index]
        if unknown:
            raise ValueError(f"RayCaster.cast: unknown parts {unknown} (parts: {self.names})")
        missing = [n for n in names if n not in part_poses_world]
        if missing:
            raise ValueError(f"RayCaster.cast: no pose for parts {missing}")
        origins = np.ascontiguousarray(origins_world, np.float32).reshape(-1, 3)
        dirs = np.ascontiguousarray(directions_world, np.float32).reshape(-1, 3)
        if len(origins) != len(dirs):
            raise ValueError(f"RayCaster.cast: {len(origins)} origins but {len(dirs)} directions")
        n = len(dirs)
        if n == 0 or not names:
            return np.full(n, np.inf, np.float32), np.zeros((n, 3), np.float32), np.full(n, -1, np.int32)
        ids = np.array([self._meshes[self._index[name]].id for name in names], np.uint64)
        poses = np.stack([np.asarray(part_poses_world[name], np.float64) for name in names])  # (K, 4, 4)
        t = wp.zeros(n, dtype=float, device=self.device)
        normals = wp.zeros(n, dtype=wp.vec3, device=self.device)
        part = wp.zeros(n, dtype=wp.int32, device=self.device)
        wp.launch(closest_hit, dim=n, device=self.device,
                  inputs=[wp.array(ids, dtype=wp.uint64, device=self.device),
                          wp.array(rigid_inverse(poses).astype(np.float32), dtype=wp.mat44, device=self.device),
                          wp.array(poses.astype(np.float32), dtype=wp.mat44, device=self.device),
                          wp.array(origins, dtype=wp.vec3, device=self.device),
                          wp.array(dirs, dtype=wp.vec3, device=self.device), float(max_t_m)],
                  outputs=[t, normals, part])
        return t.numpy(), normals.numpy(), part.numpy()
