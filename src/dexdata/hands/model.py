"""The in-memory kinematic model of a hand, independent of the file format it came from.

Frames: every ``origin_*`` is a 4x4 homogeneous transform, float64, in metres. A joint's origin is
the pose of its child link frame in its parent link frame at joint value 0 (URDF convention); the
joint axis is expressed in the child link frame. A geom's origin is its pose in its link frame.
Capsules and cylinders are aligned with their local z axis; ``length_m`` is the length of the
straight part (capsule: without the two hemispherical caps).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexdata.errors import ReleaseError
from dexdata.transforms import axis_angle_to_matrix, make_transform


@dataclass(frozen=True)
class Geom:
    """One collision shape of a link.

    kind: ``box`` (``half_extents_m``), ``sphere`` (``radius_m``), ``capsule`` and ``cylinder``
    (``radius_m``, ``length_m``), or ``mesh`` (``mesh_path``, ``mesh_scale``).
    """

    kind: str
    origin_link: np.ndarray  # (4, 4) pose of the geom in its link frame
    half_extents_m: tuple[float, float, float] | None = None
    radius_m: float | None = None
    length_m: float | None = None
    mesh_path: str | None = None
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Mimic:
    """q_joint = multiplier * q_source + offset."""

    source: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # "revolute" | "prismatic" | "fixed"
    parent: str
    child: str
    origin_parent: np.ndarray  # (4, 4) child frame in parent frame at q = 0
    axis_child: np.ndarray  # (3,) unit axis in the child frame (zeros for fixed)
    lower: float = 0.0  # rad or m
    upper: float = 0.0
    mimic: Mimic | None = None


@dataclass(frozen=True)
class Link:
    name: str
    geoms: tuple[Geom, ...] = ()
    mass_kg: float = 0.0
    com_link: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia_link: tuple[float, float, float, float, float, float] = (0.0,) * 6  # ixx iyy izz ixy ixz iyz


@dataclass
class HandModel:
    """A fixed-base hand rooted at ``root_link``: links, joints in topological order.

    ``actuated`` are the joints that the optimiser drives (independent DoF, in order); every other
    non-fixed joint has a ``mimic`` relation onto an actuated joint, or is locked at ``locked``.
    """

    name: str
    source_path: str
    root_link: str
    links: dict[str, Link]
    joints: list[Joint]  # topological order: a joint's parent link is the root or a child of an earlier joint
    actuated: list[str]
    locked: dict[str, float] = field(default_factory=dict)


def joint_motion(joint: Joint, value: float) -> np.ndarray:
    """(4, 4) motion of the child frame relative to the joint frame at ``value`` (rad or m)."""
    if joint.kind == "revolute":
        return make_transform(rot=axis_angle_to_matrix(joint.axis_child, value))
    if joint.kind == "prismatic":
        return make_transform(pos=np.asarray(joint.axis_child) * value)
    return np.eye(4)


# ----------------------------------------------------------------------------------------------
# Queries on a HandModel
# ----------------------------------------------------------------------------------------------


def link_names(model: HandModel) -> list[str]:
    """All links in topological order: the root first, then each joint's child in joint order."""
    return [model.root_link] + [j.child for j in model.joints]


def movable_joints(model: HandModel) -> list[Joint]:
    """The non-fixed joints (revolute, prismatic) in topological order."""
    return [j for j in model.joints if j.kind != "fixed"]


def joint_by_name(model: HandModel) -> dict[str, Joint]:
    return {j.name: j for j in model.joints}


def joint_by_child(model: HandModel) -> dict[str, Joint]:
    """Map child link name -> the joint that connects it to its parent."""
    return {j.child: j for j in model.joints}


def resolve_mimic(model: HandModel, joint_name: str) -> tuple[str, float, float]:
    """Follow a mimic chain down to an actuated joint.

    Returns ``(actuated_source, multiplier, offset)`` with
    ``q[joint_name] = multiplier * q[actuated_source] + offset``. An actuated joint resolves to
    ``(joint_name, 1.0, 0.0)``. Raises ValueError on a cycle, a locked or missing source.
    """
    joints = joint_by_name(model)
    actuated = set(model.actuated)
    mult, off = 1.0, 0.0
    seen: list[str] = []
    name = joint_name
    while name not in actuated:
        if name in seen:
            raise ValueError(f"mimic cycle {' -> '.join(seen + [name])}")
        seen.append(name)
        joint = joints.get(name)
        if joint is None:
            raise ValueError(f"mimic source joint {name!r} (reached from {joint_name!r}) is not in the model")
        if joint.mimic is None:
            raise ValueError(
                f"joint {name!r} (reached from {joint_name!r}) is neither actuated, locked nor a mimic joint"
            )
        # q_name = m * q_src + o ; substitute into the running relation q = mult * q_name + off
        off = mult * joint.mimic.offset + off
        mult = mult * joint.mimic.multiplier
        name = joint.mimic.source
    return name, mult, off


def validate_model(model: HandModel) -> None:
    """Check the structural invariants documented on :class:`HandModel`.

    Raises ValueError with a message naming the offending joint or link.
    """
    if model.root_link not in model.links:
        raise ValueError(f"root link {model.root_link!r} is not among the links")
    known = {model.root_link}
    children = set()
    for j in model.joints:
        if j.kind not in ("revolute", "prismatic", "fixed"):
            raise ValueError(f"joint {j.name!r}: unsupported kind {j.kind!r}")
        if j.parent not in known:
            raise ValueError(f"joint {j.name!r}: parent link {j.parent!r} is not the root or an earlier child")
        if j.child in children or j.child == model.root_link:
            raise ValueError(f"joint {j.name!r}: link {j.child!r} has two parents (kinematic loop)")
        if j.child not in model.links or j.parent not in model.links:
            raise ValueError(f"joint {j.name!r}: link missing from the link table")
        children.add(j.child)
        known.add(j.child)
    extra = set(model.links) - known
    if extra:
        raise ValueError(f"links not connected to root {model.root_link!r}: {sorted(extra)}")
    joints = joint_by_name(model)
    for name in model.actuated:
        if name not in joints:
            raise ValueError(f"actuated joint {name!r} is not in the model")
        if joints[name].kind == "fixed":
            raise ValueError(f"actuated joint {name!r} is a fixed joint")
        if name in model.locked:
            raise ValueError(f"joint {name!r} is both actuated and locked")
    if len(set(model.actuated)) != len(model.actuated):
        raise ValueError(f"actuated joints listed twice: {model.actuated}")
    for name in model.locked:
        if name not in joints or joints[name].kind == "fixed":
            raise ValueError(f"locked joint {name!r} is not a movable joint of the model")
    for j in movable_joints(model):
        if j.name in model.actuated or j.name in model.locked:
            continue
        resolve_mimic(model, j.name)  # raises with a reason


def subtree(model: HandModel, root_link: str) -> HandModel:
    """The part of ``model`` at and below ``root_link`` (everything above is dropped).

    Actuated/locked joints that fall outside the subtree are dropped as well; the root link's frame
    becomes the model frame.
    """
    if root_link not in model.links:
        raise ValueError(f"root link {root_link!r} is not a link of the model (links: {sorted(model.links)})")
    keep = {root_link}
    joints = []
    for j in model.joints:  # topological order: a parent is seen before its children
        if j.parent in keep:
            keep.add(j.child)
            joints.append(j)
    names = {j.name for j in joints}
    return HandModel(
        name=model.name,
        source_path=model.source_path,
        root_link=root_link,
        links={k: v for k, v in model.links.items() if k in keep},
        joints=joints,
        actuated=[a for a in model.actuated if a in names],
        locked={k: v for k, v in model.locked.items() if k in names},
    )


def configure(
    model: HandModel,
    actuated: list[str] | None = None,
    mimic_overrides: dict[str, Mimic] | None = None,
    locked: dict[str, float] | None = None,
) -> HandModel:
    """Set the actuated joints, override mimic relations and lock joints; then validate.

    ``actuated`` joints lose any mimic relation they had in the file (they become independent).
    Locked joints lose their mimic relation as well. Raises ValueError naming the joint.
    """
    import dataclasses

    joints = joint_by_name(model)
    mimic_overrides = dict(mimic_overrides or {})
    locked = dict(model.locked if locked is None else locked)
    actuated = list(model.actuated if actuated is None else actuated)
    for name in list(mimic_overrides) + list(locked) + actuated:
        if name not in joints:
            raise ValueError(f"joint {name!r} is not in the model (movable joints: {[j.name for j in movable_joints(model)]})")
    new_joints = []
    for j in model.joints:
        if j.name in actuated or j.name in locked:
            j = dataclasses.replace(j, mimic=None)
        elif j.name in mimic_overrides:
            j = dataclasses.replace(j, mimic=mimic_overrides[j.name])
        new_joints.append(j)
    out = HandModel(
        name=model.name,
        source_path=model.source_path,
        root_link=model.root_link,
        links=dict(model.links),
        joints=new_joints,
        actuated=actuated,
        locked={k: float(v) for k, v in locked.items()},
    )
    validate_model(out)
    return out


# ----------------------------------------------------------------------------------------------
# Collision meshes
# ----------------------------------------------------------------------------------------------


def geom_mesh(geom: Geom, sphere_subdivisions: int = 2, sections: int = 24):
    """A triangle mesh (trimesh.Trimesh) of one geom, in its LINK frame (origin applied)."""
    import trimesh

    if geom.kind == "box":
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(geom.half_extents_m, dtype=np.float64))
    elif geom.kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=sphere_subdivisions, radius=geom.radius_m)
    elif geom.kind == "capsule":
        mesh = trimesh.creation.capsule(height=geom.length_m, radius=geom.radius_m, count=[sections, sections])
    elif geom.kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=geom.radius_m, height=geom.length_m, sections=sections)
    elif geom.kind == "mesh":
        loaded = trimesh.load(geom.mesh_path, force="mesh", process=False)
        mesh = trimesh.Trimesh(vertices=np.asarray(loaded.vertices, dtype=np.float64), faces=loaded.faces, process=True)
        mesh.apply_transform(np.diag([*(float(s) for s in geom.mesh_scale), 1.0]))
    else:
        raise ValueError(f"unknown geom kind {geom.kind!r}")
    mesh.apply_transform(np.asarray(geom.origin_link, dtype=np.float64))
    return mesh


def link_collision_mesh(model: HandModel, link_name: str):
    """All collision geoms of a link merged into one trimesh.Trimesh in the link frame.

    Primitives are tessellated; meshes are loaded with their scale. A link without geoms gives an
    empty mesh (0 vertices). The result is the concatenation of closed parts (each part
    watertight-ish; parts may overlap).
    """
    import trimesh

    link = model.links[link_name]
    parts = [geom_mesh(g) for g in link.geoms]
    if not parts:
        return trimesh.Trimesh(vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    if len(parts) == 1:
        return parts[0]
    return trimesh.util.concatenate(parts)


def link_collision_meshes(model: HandModel, link_names, where) -> dict:
    """Link name -> :func:`link_collision_mesh` (trimesh, link frame) of each of ``link_names`` that
    has collision geometry (links without faces left out), in their order. A mesh that cannot be
    read is a ReleaseError naming ``where`` (the model's folder or file) and the link."""
    out = {}
    for name in link_names:
        try:
            mesh = link_collision_mesh(model, name)
        except (OSError, ValueError) as exc:
            raise ReleaseError(f"{where}: hand link {name!r}: collision mesh cannot be read ({exc})") from exc
        if len(mesh.faces):
            out[name] = mesh
    return out
