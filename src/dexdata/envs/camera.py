"""The benchmark's single-view object point cloud, without a renderer: a fixed pinhole camera
whose pixels are rays cast against the object's meshes (:class:`dexdata.kernels.raycast.RayCaster`).

The camera (:class:`CameraParams`) looks from ``eye_world_m`` at ``target_world_m`` (defaults: 0.9 m
in front of and 0.6 m above the table centre, aimed 0.2 m above it, so that an object on the table
and one lifted 0.45 m are both in view). Only the object is in the ray-cast scene: the hand does
not occlude it (docs/benchmark.md, "Environments"). A pixel whose ray cannot reach the object does
not matter, so a cast covers only the pixel window of the parts' projected bounding boxes (every
other pixel is a miss: the same points as casting the whole image, at a fraction of the rays).

Sampling to ``num_points`` (:func:`sample_points`) is deterministic: the hits in pixel order
(row-major), taken at evenly spaced ranks; fewer hits than ``num_points`` are repeated in that
order; no hit at all gives zeros (``num_visible`` says how many pixels hit).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from dexdata.kernels.raycast import RayCaster
from dexdata.kernels_setup import init_warp


@dataclass(frozen=True)
class CameraParams:
    """A fixed pinhole camera in the world frame (metres; image y points down)."""

    eye_world_m: tuple[float, float, float] = (0.9, 0.0, 0.6)
    target_world_m: tuple[float, float, float] = (0.0, 0.0, 0.2)
    up_world: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width_px: int = 640
    height_px: int = 480
    fov_y_deg: float = 50.0
    max_depth_m: float = 3.0

    def __post_init__(self):
        if self.width_px < 1 or self.height_px < 1 or not 0.0 < self.fov_y_deg < 180.0 or self.max_depth_m <= 0:
            raise ValueError(f"CameraParams: {self} (width/height >= 1 px, 0 < fov_y_deg < 180, max_depth_m > 0)")

    @property
    def focal_px(self) -> float:
        return 0.5 * self.height_px / np.tan(np.radians(self.fov_y_deg) / 2.0)

    def axes_world(self) -> np.ndarray:
        """(3, 3) rows: the camera's right, down and forward unit vectors in the world frame."""
        eye, target = np.asarray(self.eye_world_m, np.float64), np.asarray(self.target_world_m, np.float64)
        forward = target - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(self.up_world, np.float64))
        if np.linalg.norm(right) < 1e-9:
            raise ValueError(f"CameraParams: up_world {self.up_world} is parallel to the viewing direction")
        right /= np.linalg.norm(right)
        return np.stack([right, np.cross(forward, right), forward])


def sample_points(points: np.ndarray, num_points: int) -> np.ndarray:
    """(num_points, 3) of the hits ``points`` (H, 3) in pixel order (module docstring)."""
    h = len(points)
    if h == 0:
        return np.zeros((num_points, 3), np.float32)
    idx = (np.arange(num_points) * h) // num_points if h >= num_points else np.arange(num_points) % h
    return np.asarray(points[idx], np.float32)


class ObjectCamera:
    """The object point cloud of one object (its meshes built once).

    Args:
        parts: part name -> ``(vertices (V, 3) [m] in the part frame, faces (F, 3))``: a rigid
            object's one part, or an articulated object's links.
        params: the camera. kernel_cache: warp's kernel cache folder (None: warp's default).
    """

    def __init__(self, parts: Mapping[str, tuple[np.ndarray, np.ndarray]], params: CameraParams | None = None,
                 kernel_cache: str | None = None):
        init_warp(kernel_cache)
        self.params = p = params or CameraParams()
        self.caster = RayCaster(parts)
        self._corners = {}
        for name, (verts, _) in parts.items():
            v = np.asarray(verts, np.float64)
            lo, hi = v.min(axis=0), v.max(axis=0)
            self._corners[name] = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                            for z in (lo[2], hi[2])])
        self.eye_world_m = np.asarray(p.eye_world_m, np.float64)
        self.axes = p.axes_world()
        u, v = np.meshgrid(np.arange(p.width_px) + 0.5, np.arange(p.height_px) + 0.5)
        cam = np.stack([(u - p.width_px / 2) / p.focal_px, (v - p.height_px / 2) / p.focal_px,
                        np.ones_like(u)], axis=-1)  # (H, W, 3): right, down, forward
        dirs = cam @ self.axes
        self._dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)

    def _window(self, part_poses_world: Mapping[str, np.ndarray]) -> tuple[slice, slice] | None:
        """The pixel rows and columns the parts' bounding boxes project into (None: no pixel)."""
        p = self.params
        corners = np.concatenate([c @ np.asarray(part_poses_world[n])[:3, :3].T + np.asarray(part_poses_world[n])[:3, 3]
                                  for n, c in self._corners.items()])
        cam = (corners - self.eye_world_m) @ self.axes.T
        if np.any(cam[:, 2] <= 1e-6):  # a box corner at or behind the eye: the whole image
            return slice(0, p.height_px), slice(0, p.width_px)
        u = cam[:, 0] / cam[:, 2] * p.focal_px + p.width_px / 2
        v = cam[:, 1] / cam[:, 2] * p.focal_px + p.height_px / 2
        c0, c1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 1, p.width_px)
        r0, r1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 1, p.height_px)
        if c0 >= c1 or r0 >= r1:
            return None
        return slice(r0, r1), slice(c0, c1)

    def hits(self, part_poses_world: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(points (H, 3) [m], normals (H, 3)) in the world frame of every pixel that hits the
        object, in pixel order (row-major)."""
        window = self._window(part_poses_world)
        if window is None:
            return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32)
        dirs = self._dirs[window].reshape(-1, 3)
        origins = np.broadcast_to(self.eye_world_m, dirs.shape)
        t, normals = self.caster.cast(part_poses_world, origins, dirs, self.params.max_depth_m)
        hit = np.isfinite(t)
        return (self.eye_world_m + dirs[hit] * t[hit, None]).astype(np.float32), normals[hit]

    def points(self, part_poses_world: Mapping[str, np.ndarray], num_points: int) -> tuple[np.ndarray, int]:
        """((num_points, 3) float32 object points in the world frame, number of pixels that hit)."""
        pts, _ = self.hits(part_poses_world)
        return sample_points(pts, num_points), len(pts)
