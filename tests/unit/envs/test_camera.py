"""The ray-cast object point cloud (:mod:`dexdata.envs.camera`, :mod:`dexdata.kernels.raycast`):
real warp mesh queries against real meshes, checked against trimesh's own ray-triangle tests and
closest points."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.envs.camera import CameraParams, ObjectCamera, sample_points
from dexdata.kernels.raycast import RayCaster


def _pose(pos, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    out[:3, 3] = pos
    return out


@pytest.fixture(scope="module")
def cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)


def test_points_lie_on_the_visible_surface(cylinder):
    cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)})
    pose = _pose([0.02, -0.01, 0.06], [0.3, 0.2, 0.1])
    points, normals = cam.hits({"object": pose})
    assert len(points) > 1000
    world = cylinder.copy()
    world.apply_transform(pose)
    _, dist, _ = trimesh.proximity.closest_point(world, points)
    assert dist.max() < 1e-3  # on the mesh
    to_eye = cam.eye_world_m - points
    assert np.all(np.einsum("ij,ij->i", normals, to_eye) > 0)  # on faces turned to the camera
    # the visible surface: no other part of the mesh between the eye and the point
    dirs = -to_eye / np.linalg.norm(to_eye, axis=1, keepdims=True)
    sub = np.arange(0, len(points), max(1, len(points) // 200))
    locs, rays, _ = world.ray.intersects_location(np.repeat(cam.eye_world_m[None], len(sub), 0), dirs[sub])
    first = np.full(len(sub), np.inf)
    np.minimum.at(first, rays, np.linalg.norm(locs - cam.eye_world_m, axis=1))
    np.testing.assert_allclose(first, np.linalg.norm(to_eye[sub], axis=1), atol=1e-4)
    # the far side is not seen: every point's normal has a component towards the eye, none away
    sampled, count = cam.points({"object": pose}, 512)
    assert sampled.shape == (512, 3) and sampled.dtype == np.float32 and count == len(points)


def test_window_cast_equals_the_full_image(cylinder):
    params = CameraParams(width_px=96, height_px=72)
    cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)}, params)
    pose = _pose([0.0, 0.05, 0.3], [0.0, 0.5, 0.0])
    windowed, _ = cam.hits({"object": pose})
    dirs = cam._dirs.reshape(-1, 3)
    t, _ = cam.caster.cast({"object": pose}, np.broadcast_to(cam.eye_world_m, dirs.shape), dirs, params.max_depth_m)
    full = (cam.eye_world_m + dirs * t[:, None])[np.isfinite(t)]
    np.testing.assert_allclose(windowed, full, atol=1e-6)


def test_raycaster_agrees_with_trimesh_over_two_moving_parts(cylinder):
    box = trimesh.creation.box(extents=(0.2, 0.1, 0.04))
    caster = RayCaster({"lid": (box.vertices, box.faces), "body": (cylinder.vertices, cylinder.faces)})
    poses = {"lid": _pose([0.0, 0.0, 0.2], [0.4, 0.0, 0.0]), "body": _pose([0.05, 0.0, 0.06])}
    rng = np.random.default_rng(0)
    origins = np.tile([0.6, 0.1, 0.4], (300, 1))
    targets = rng.uniform([-0.1, -0.08, 0.0], [0.1, 0.08, 0.25], (300, 3))
    dirs = (targets - origins) / np.linalg.norm(targets - origins, axis=1, keepdims=True)
    t, normals = caster.cast(poses, origins, dirs, 5.0)
    scene = trimesh.util.concatenate([box.copy().apply_transform(poses["lid"]),
                                      cylinder.copy().apply_transform(poses["body"])])
    locs, rays, _ = scene.ray.intersects_location(origins, dirs)
    want = np.full(len(dirs), np.inf)
    np.minimum.at(want, rays, np.linalg.norm(locs - origins[rays], axis=1))
    assert np.isfinite(want).sum() > 100 and (~np.isfinite(want)).sum() > 10
    np.testing.assert_array_equal(np.isfinite(t), np.isfinite(want))
    hit = np.isfinite(t)
    np.testing.assert_allclose(t[hit], want[hit], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(normals[hit], axis=1), 1.0, atol=1e-5)
    with pytest.raises(ValueError, match="no pose for parts"):
        caster.cast({"lid": poses["lid"]}, origins, dirs, 5.0)


def test_sampling_is_deterministic_and_fills_num_points():
    pts = np.arange(30, dtype=np.float32).reshape(10, 3)
    np.testing.assert_array_equal(sample_points(pts, 5), pts[[0, 2, 4, 6, 8]])
    np.testing.assert_array_equal(sample_points(pts, 12), pts[[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0, 1]])
    np.testing.assert_array_equal(sample_points(pts[:0], 4), np.zeros((4, 3), np.float32))


def test_an_object_out_of_view_gives_no_points(cylinder):
    cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)})
    points, count = cam.points({"object": _pose([3.0, 0.0, 0.5])}, 64)  # behind the camera
    assert count == 0 and not points.any()
    with pytest.raises(ValueError, match="parallel"):
        CameraParams(eye_world_m=(0.0, 0.0, 1.0), target_world_m=(0.0, 0.0, 0.0)).axes_world()
