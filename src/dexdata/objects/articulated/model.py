"""The in-memory articulated object (links, joints, the interactable joint) and the geometry helpers
every part of this package shares: the folder layout's names, mesh building blocks, link poses.

Frames: ``_obj`` is the object frame (the root link's frame), ``_link`` a link's URDF frame, joints at
their ``initial`` value unless said otherwise. Lengths in metres, angles in radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation


URDF_FILE = "mobility.urdf"


ARTICULATION_JSON = "articulation.json"


MESH_DIR = "meshes"


SCHEMA_VERSION = 1


MOVABLE_TYPES = ("revolute", "prismatic")


JOINT_TYPES = ("revolute", "prismatic", "continuous", "fixed")


# revolute opening target: this far from the closed value
OPEN_DELTA_RAD = 0.5


# prismatic opening target: this far from the closed value, or 80% of the travel if shorter
OPEN_DELTA_M = 0.1


# passive joint damping: a freely moving part loses its speed with this time constant
DAMPING_TIME_S = 0.2


# PhysX articulation joint friction coefficient (unitless) written for every movable joint
JOINT_FRICTION_COEF = 0.01


@dataclass
class ArticulatedLink:
    """One link: its closed surface and its convex collision parts, both in the link frame (m).

    ``geometry`` says how ``mesh`` was made: ``procedural``, ``watertight`` (ingested, already a
    closed volume), ``repaired`` (cleaned / holes filled), ``remeshed`` (voxel remesh),
    ``convex_hull`` (repair failed, the hull is used) or ``none`` (the link has no geometry).
    ``convex_method`` says how ``convex_parts`` were made: ``exact``, ``coacd`` or ``convex_hull``.
    """

    name: str
    mesh: trimesh.Trimesh | None
    convex_parts: list[trimesh.Trimesh]
    geometry: str = "procedural"
    convex_method: str = "exact"


@dataclass
class ArticulatedJoint:
    """One URDF joint. ``origin_parent`` (4, 4) is the joint (= child link) frame in the parent
    link frame at joint value 0; ``axis_joint`` (3,) is the unit axis in the joint frame; ``lower``
    and ``upper`` are in rad (revolute) or m (prismatic), None for continuous and fixed joints;
    ``initial`` is the value the object is built and loaded at."""

    name: str
    type: str
    parent: str
    child: str
    origin_parent: np.ndarray
    axis_joint: np.ndarray
    lower: float | None = None
    upper: float | None = None
    initial: float = 0.0


@dataclass
class ArticulatedObject:
    """A whole articulated object; the root link (static) is ``links[0]``.

    The interactable joint is ``interactable_joint``; it is closed at ``closed`` (its
    ``initial``), opens in the direction ``opening_sign`` (+1 or -1) and ``open_target`` is the
    opening goal. ``handle_pos_obj_m`` (3,) is a graspable point in the object frame at the
    initial configuration; ``handle_source`` is ``procedural`` (the generated handle) or
    ``heuristic`` (estimated from the moving part's geometry).
    """

    family: str
    seed: int | None
    params: dict[str, Any]
    links: list[ArticulatedLink]
    joints: list[ArticulatedJoint]
    interactable_joint: str
    closed: float
    opening_sign: int
    open_target: float
    handle_pos_obj_m: np.ndarray
    handle_source: str = "procedural"
    source: str | None = None

    @property
    def root_link(self) -> str:
        return self.links[0].name

    def joint(self, name: str) -> ArticulatedJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"no joint named {name!r}; joints: {[j.name for j in self.joints]}")


def plain_mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(
        vertices=np.ascontiguousarray(vertices, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int64),
        process=False,
    )


def concat_meshes(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Stack meshes into one (shells stay separate: no vertex is merged)."""
    verts, faces, offset = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces) + offset)
        offset += len(m.vertices)
    return plain_mesh(np.concatenate(verts), np.concatenate(faces))


def translated_mesh(mesh: trimesh.Trimesh, offset_m: np.ndarray) -> trimesh.Trimesh:
    return plain_mesh(np.asarray(mesh.vertices) + np.asarray(offset_m, np.float64), mesh.faces)


def box_mesh(lo_m, hi_m) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo_m, np.float64), np.asarray(hi_m, np.float64)
    if np.any(hi - lo <= 0.0):
        raise ValueError(f"box with non-positive size: lo={lo.tolist()}, hi={hi.tolist()}")
    box = trimesh.creation.box(extents=hi - lo)
    return plain_mesh(np.asarray(box.vertices) + 0.5 * (lo + hi), box.faces)


def transformed_mesh(mesh: trimesh.Trimesh, t: np.ndarray) -> trimesh.Trimesh:
    return plain_mesh(trimesh.transform_points(np.asarray(mesh.vertices), t), mesh.faces)


def convex_hull_mesh(vertices: np.ndarray, min_thickness_m: float) -> trimesh.Trimesh:
    """The convex hull of points; flat point sets are thickened to ``min_thickness_m`` first."""
    pts = np.asarray(vertices, np.float64)
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    thin = vt[-1]
    extent = np.ptp(centred @ thin)
    if extent < min_thickness_m:
        pts = np.concatenate([pts + thin * 0.5 * min_thickness_m, pts - thin * 0.5 * min_thickness_m])
    hull = trimesh.convex.convex_hull(pts)
    return plain_mesh(hull.vertices, hull.faces)


def joint_motion(joint: ArticulatedJoint, q: float) -> np.ndarray:
    """(4, 4) motion of the child in the joint frame at joint value ``q`` (rad or m)."""
    t = np.eye(4)
    if joint.type in ("revolute", "continuous"):
        t[:3, :3] = Rotation.from_rotvec(joint.axis_joint * q).as_matrix()
    elif joint.type == "prismatic":
        t[:3, 3] = joint.axis_joint * q
    return t


def link_poses(root: str, joints: Sequence[ArticulatedJoint]) -> dict[str, np.ndarray]:
    """(4, 4) pose of every link (reachable from ``root``) in the root frame, joints at ``initial``."""
    children: dict[str, list[ArticulatedJoint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    poses = {root: np.eye(4)}
    stack = [root]
    while stack:
        parent = stack.pop()
        for j in children.get(parent, []):
            poses[j.child] = poses[parent] @ j.origin_parent @ joint_motion(j, j.initial)
            stack.append(j.child)
    return poses


def bbox_obj(obj: ArticulatedObject) -> np.ndarray:
    """(2, 3) bounding box of every link surface in the object frame at the initial configuration."""
    poses = link_poses(obj.root_link, obj.joints)
    pts = np.concatenate([trimesh.transform_points(np.asarray(l.mesh.vertices), poses[l.name])
                          for l in obj.links if l.mesh is not None])
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


def opening_target(joint_type: str, closed: float, sign: int, lower: float, upper: float) -> float:
    """Closed + sign * 0.5 rad (revolute) or + sign * min(0.1 m, 80% of the travel) (prismatic),
    clipped into the joint range."""
    room = (upper - closed) if sign > 0 else (closed - lower)
    delta = OPEN_DELTA_RAD if joint_type == "revolute" else min(OPEN_DELTA_M, 0.8 * room)
    return float(np.clip(closed + sign * min(delta, room), lower, upper))


def translation_matrix(p_m) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p_m
    return t
