"""The ray-cast object point cloud (:mod:`dexdata.envs.camera`, :mod:`dexdata.kernels.raycast`):
real warp mesh queries against real meshes, checked against trimesh's own ray-triangle tests and
closest points; the hand's occlusion with a real hand link (the Inspire palm's collision mesh)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.config import REPO_ROOT, load_config
from dexdata.envs.camera import OBJECT_KEY, CameraParams, ObjectCamera, sample_points
from dexdata.hands.folders import load_model_dir
from dexdata.hands.model import link_collision_mesh
from dexdata.hands.stage import build_hand_model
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
    t, _ = cam.caster.cast({OBJECT_KEY + "object": pose}, np.broadcast_to(cam.eye_world_m, dirs.shape), dirs, params.max_depth_m)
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
    # the part hit first: the nearer of the two meshes' own first hits (trimesh, mesh by mesh)
    per_part = []
    for name, mesh in (("lid", box), ("body", cylinder)):
        locs, rays, _ = mesh.copy().apply_transform(poses[name]).ray.intersects_location(origins, dirs)
        first = np.full(len(dirs), np.inf)
        np.minimum.at(first, rays, np.linalg.norm(locs - origins[rays], axis=1))
        per_part.append(first)
    t_all, _, part = caster.cast_parts(poses, origins, dirs, 5.0)
    np.testing.assert_array_equal(t_all, t)
    np.testing.assert_array_equal(part[hit], np.argmin(np.stack(per_part), axis=0)[hit])
    assert set(part[~hit]) == {-1} and {0, 1} <= set(part[hit])
    # a subset of the parts, indexed in the order named
    t_body, _, part_body = caster.cast_parts(poses, origins, dirs, 5.0, ["body"])
    np.testing.assert_allclose(t_body[np.isfinite(per_part[1])], per_part[1][np.isfinite(per_part[1])], atol=1e-5)
    assert set(part_body) <= {-1, 0} and np.array_equal(part_body == 0, np.isfinite(per_part[1]))
    with pytest.raises(ValueError, match="no pose for parts"):
        caster.cast({"lid": poses["lid"]}, origins, dirs, 5.0)
    with pytest.raises(ValueError, match="unknown parts"):
        caster.cast_parts(poses, origins, dirs, 5.0, ["handle"])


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


@pytest.fixture(scope="module")
def palm(tmp_path_factory) -> trimesh.Trimesh:
    """The Inspire hand's palm link: its collision mesh in the link frame (the hands stage's model)."""
    entry = load_config()["hands"]["registry"]["inspire"]
    model_dir = tmp_path_factory.mktemp("inspire") / "model"
    build_hand_model("inspire", entry, REPO_ROOT, model_dir)
    _, model, _ = load_model_dir(model_dir)
    return link_collision_mesh(model, "right_hand_hand_base_link")


def _centred_at(mesh: trimesh.Trimesh, centre_world_m, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The pose that puts the middle of ``mesh``'s bounding box at ``centre_world_m``."""
    pose = _pose([0.0, 0.0, 0.0], rotvec)
    pose[:3, 3] = np.asarray(centre_world_m) - pose[:3, :3] @ mesh.bounds.mean(axis=0)
    return pose


def _first_hit_m(mesh_world: trimesh.Trimesh, eye: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per point, trimesh's nearest hit distance [m] along the ray from ``eye`` to it (inf: none)."""
    dirs = (points - eye) / np.linalg.norm(points - eye, axis=1, keepdims=True)
    locs, rays, _ = mesh_world.ray.intersects_location(np.repeat(eye[None], len(points), 0), dirs)
    first = np.full(len(points), np.inf)
    np.minimum.at(first, rays, np.linalg.norm(locs - eye, axis=1))
    return first


def test_a_hand_link_between_the_camera_and_the_object_hides_the_points_behind_it(cylinder, palm):
    obj = {"object": _pose([0.0, 0.0, 0.06])}
    free_cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)})
    cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)}, occluders={"palm": (palm.vertices, palm.faces)})
    eye = cam.eye_world_m
    # the palm a third of the way from the object to the eye, turned to face the camera
    link = {"palm": _centred_at(palm, obj["object"][:3, 3] + (eye - obj["object"][:3, 3]) / 3, [0.0, 0.0, 0.4])}
    free, _ = free_cam.hits(obj)
    seen = cam.segments(obj, link)
    points = seen["object"][0]
    assert 0.1 * len(free) < len(points) < 0.8 * len(free)  # the palm hides part of the cylinder, not all
    # the same pixels' points, fewer of them: every point seen is a point of the unoccluded view
    keep = {tuple(p) for p in points.tolist()}
    hidden = np.array([p for p in free.tolist() if tuple(p) not in keep])
    assert len(keep) == len(points) and keep <= {tuple(p) for p in free.tolist()}
    palm_world = palm.copy().apply_transform(link["palm"])
    # no point seen lies behind the palm (trimesh's own ray test); every hidden one does
    sub = np.arange(0, len(points), max(1, len(points) // 300))
    assert np.all(_first_hit_m(palm_world, eye, points[sub]) > np.linalg.norm(points[sub] - eye, axis=1))
    sub = np.arange(0, len(hidden), max(1, len(hidden) // 300))
    assert np.all(_first_hit_m(palm_world, eye, hidden[sub]) < np.linalg.norm(hidden[sub] - eye, axis=1))
    # the hand's own segment: points on the palm's surface, in front of the object's window
    hand = seen["occluder"][0]
    assert len(hand) >= len(hidden)
    _, dist, _ = trimesh.proximity.closest_point(palm_world, hand[:: max(1, len(hand) // 300)])
    assert dist.max() < 1e-3
    sampled, count = cam.points(obj, 256, link)
    assert count == len(points) and sampled.shape == (256, 3)
    np.testing.assert_array_equal(sampled, cam.points(obj, 256, link)[0])  # deterministic
    with pytest.raises(ValueError, match=r"no pose for occluders \['palm'\]"):
        cam.hits(obj)


def test_a_hand_away_from_the_objects_view_changes_no_point(cylinder, palm):
    obj = {"object": _pose([0.0, 0.0, 0.06], [0.2, 0.0, 0.3])}
    free_cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)})
    cam = ObjectCamera({"object": (cylinder.vertices, cylinder.faces)}, occluders={"palm": (palm.vertices, palm.faces)})
    free, free_normals = free_cam.hits(obj)
    assert len(free) > 1000
    for where in ([0.0, 0.5, 0.1],  # beside the object: outside its pixel window
                  [-0.15, 0.0, 0.06]):  # behind the object from the camera: inside the window, farther
        link = {"palm": _centred_at(palm, where)}
        points, normals = cam.hits(obj, link)
        np.testing.assert_array_equal(points, free)
        np.testing.assert_array_equal(normals, free_normals)
        assert cam._occluders_in_view(cam._window(obj), obj, link) == []  # culled: not cast at all
