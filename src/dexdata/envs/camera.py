"""The benchmark's single-view object point cloud, without a renderer: a fixed pinhole camera
whose pixels are rays cast against the object's meshes and the meshes that can hide it, the hand's
links (:class:`dexdata.kernels.raycast.RayCaster`).

The camera (:class:`CameraParams`) looks from ``eye_world_m`` at ``target_world_m`` (defaults: 0.9 m
in front of and 0.6 m above the table centre, aimed 0.2 m above it, so that an object on the table
and one lifted 0.45 m are both in view). A pixel is an object point when its ray's first hit is the
object: a finger between the eye and the object hides what is behind it, as in a depth view
(``occluders``: the hand's link meshes at their current poses; docs/benchmark.md, "Environments").
A pixel whose ray cannot reach the object does not matter, so a cast covers only the pixel window
of the object parts' projected bounding boxes (every other pixel is a miss: the same points as
casting the whole image, at a fraction of the rays), and only the occluders whose projected
bounding box overlaps that window and whose nearest corner is nearer than the object's farthest
one are in the cast (the others cannot hide a pixel of it): a hand far from the object's view
costs nothing and changes no point.

Sampling to ``num_points`` (:func:`sample_points`) is deterministic: the hits in pixel order
(row-major), taken at evenly spaced ranks; fewer hits than ``num_points`` are repeated in that
order; no hit at all gives zeros (``num_visible`` says how many pixels hit).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexdata.hands.model import HandModel, link_collision_meshes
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


def box_corners(vertices: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the axis-aligned bounding box of ``vertices`` (V, 3), in their frame."""
    v = np.asarray(vertices, np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def hand_link_meshes(model: HandModel, model_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Link name -> (vertices (V, 3) [m], faces (F, 3)) of every hand link with collision geometry,
    in the link frame (:func:`dexdata.hands.model.link_collision_mesh`): the ``occluders`` of an
    :class:`ObjectCamera`, posed by the links' world poses (any backend's: the URDF's link frames).
    ReleaseError naming the model folder when a mesh cannot be read."""
    return {name: (np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64))
            for name, mesh in link_collision_meshes(model, model.links, model_dir).items()}


OBJECT_KEY, OCCLUDER_KEY = "object/", "occluder/"  # the caster's part names: object parts, occluders


class ObjectCamera:
    """The object point cloud of one object (its meshes and the occluders' built once).

    Args:
        parts: part name -> ``(vertices (V, 3) [m] in the part frame, faces (F, 3))``: a rigid
            object's one part, or an articulated object's links.
        params: the camera. kernel_cache: warp's kernel cache folder (None: warp's default).
        occluders: name -> ``(vertices (V, 3) [m], faces (F, 3))`` in its own frame: meshes that hide
            the object where they are nearer the eye (the hand's links); their poses are given to
            every cast (None: nothing hides the object).
    """

    def __init__(self, parts: Mapping[str, tuple[np.ndarray, np.ndarray]], params: CameraParams | None = None,
                 kernel_cache: str | None = None,
                 occluders: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None):
        init_warp(kernel_cache)
        self.params = p = params or CameraParams()
        occluders = dict(occluders or {})
        self.part_names, self.occluder_names = list(parts), list(occluders)
        self.caster = RayCaster({**{OBJECT_KEY + n: parts[n] for n in self.part_names},
                                 **{OCCLUDER_KEY + n: occluders[n] for n in self.occluder_names}})
        self._corners = {n: box_corners(v) for n, (v, _) in parts.items()}
        self._occluder_corners = {n: box_corners(v) for n, (v, _) in occluders.items()}
        self.eye_world_m = np.asarray(p.eye_world_m, np.float64)
        self.axes = p.axes_world()
        u, v = np.meshgrid(np.arange(p.width_px) + 0.5, np.arange(p.height_px) + 0.5)
        cam = np.stack([(u - p.width_px / 2) / p.focal_px, (v - p.height_px / 2) / p.focal_px,
                        np.ones_like(u)], axis=-1)  # (H, W, 3): right, down, forward
        dirs = cam @ self.axes
        self._dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)

    def _boxes_px(self, corners: Mapping[str, np.ndarray], poses_world: Mapping[str, np.ndarray]):
        """Per box (K of them): in front of the eye (every corner), pixel columns u and rows v
        (min, max), depth along the view axis (min, max) [m]; (K,) arrays."""
        world = np.stack([c @ np.asarray(poses_world[n])[:3, :3].T + np.asarray(poses_world[n])[:3, 3]
                          for n, c in corners.items()])  # (K, 8, 3)
        cam = (world - self.eye_world_m) @ self.axes.T
        depth = cam[..., 2]
        front = np.all(depth > 1e-6, axis=1)
        safe = np.where(depth > 1e-6, depth, 1.0)
        u = cam[..., 0] / safe * self.params.focal_px + self.params.width_px / 2
        v = cam[..., 1] / safe * self.params.focal_px + self.params.height_px / 2
        return front, u.min(1), u.max(1), v.min(1), v.max(1), depth.min(1), depth.max(1)

    def _window(self, part_poses_world: Mapping[str, np.ndarray]) -> tuple[slice, slice] | None:
        """The pixel rows and columns the parts' bounding boxes project into (None: no pixel)."""
        p = self.params
        front, u0, u1, v0, v1, _, _ = self._boxes_px(self._corners, part_poses_world)
        if not np.all(front):  # a box corner at or behind the eye: the whole image
            return slice(0, p.height_px), slice(0, p.width_px)
        c0, c1 = max(int(np.floor(u0.min())) - 1, 0), min(int(np.ceil(u1.max())) + 1, p.width_px)
        r0, r1 = max(int(np.floor(v0.min())) - 1, 0), min(int(np.ceil(v1.max())) + 1, p.height_px)
        if c0 >= c1 or r0 >= r1:
            return None
        return slice(r0, r1), slice(c0, c1)

    def _occluders_in_view(self, window: tuple[slice, slice], part_poses_world: Mapping[str, np.ndarray],
                           occluder_poses_world: Mapping[str, np.ndarray]) -> list[str]:
        """The occluders that can hide a pixel of ``window`` (module docstring)."""
        if not self.occluder_names:
            return []
        missing = [n for n in self.occluder_names if n not in occluder_poses_world]
        if missing:
            raise ValueError(f"ObjectCamera: no pose for occluders {missing}")
        far_m = self._boxes_px(self._corners, part_poses_world)[6].max()
        front, u0, u1, v0, v1, near, _ = self._boxes_px(self._occluder_corners, occluder_poses_world)
        rows, cols = window
        overlaps = (u1 >= cols.start) & (u0 <= cols.stop) & (v1 >= rows.start) & (v0 <= rows.stop) & (near < far_m)
        return [n for n, keep in zip(self.occluder_names, ~front | overlaps) if keep]

    def segments(self, part_poses_world: Mapping[str, np.ndarray],
                 occluder_poses_world: Mapping[str, np.ndarray] | None = None
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{"object": (points (H, 3) [m], normals (H, 3)), "occluder": (...)}`` in the world frame,
        in pixel order (row-major): the pixels of the object's window whose first hit is the object,
        and those whose first hit is an occluder (the hand where it hides the object's box; the hand
        elsewhere in the image is not cast)."""
        empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32))
        window = self._window(part_poses_world)
        if window is None:
            if self.occluder_names and occluder_poses_world is None:
                raise ValueError(f"ObjectCamera: no pose for occluders {self.occluder_names}")
            return {"object": empty, "occluder": empty}
        occluding = self._occluders_in_view(window, part_poses_world, occluder_poses_world or {})
        names = [OBJECT_KEY + n for n in self.part_names] + [OCCLUDER_KEY + n for n in occluding]
        poses = {**{OBJECT_KEY + n: part_poses_world[n] for n in self.part_names if n in part_poses_world},
                 **{OCCLUDER_KEY + n: occluder_poses_world[n] for n in occluding}}
        dirs = self._dirs[window].reshape(-1, 3)
        origins = np.broadcast_to(self.eye_world_m, dirs.shape)
        t, normals, part = self.caster.cast_parts(poses, origins, dirs, self.params.max_depth_m, names)
        first_object = (part >= 0) & (part < len(self.part_names))
        return {key: ((self.eye_world_m + dirs[hit] * t[hit, None]).astype(np.float32), normals[hit])
                for key, hit in (("object", first_object), ("occluder", part >= len(self.part_names)))}

    def hits(self, part_poses_world: Mapping[str, np.ndarray],
             occluder_poses_world: Mapping[str, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (H, 3) [m], normals (H, 3)) in the world frame of every pixel whose first hit is
        the object, in pixel order (row-major)."""
        return self.segments(part_poses_world, occluder_poses_world)["object"]

    def points(self, part_poses_world: Mapping[str, np.ndarray], num_points: int,
               occluder_poses_world: Mapping[str, np.ndarray] | None = None) -> tuple[np.ndarray, int]:
        """((num_points, 3) float32 object points in the world frame, number of pixels that see the object)."""
        pts, _ = self.hits(part_poses_world, occluder_poses_world)
        return sample_points(pts, num_points), len(pts)
