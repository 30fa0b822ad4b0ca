"""Writing an articulated object as a folder: ``mobility.urdf`` (collision-only: per link an
``<inertial>`` and one ``<collision>`` per convex part), ``articulation.json`` (the metadata), and the
link meshes (``meshes/<link>.obj``, ``meshes/<link>/convex_NNN.obj``), atomically.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.objects.articulated.families import generate_articulated
from dexdata.objects.articulated.model import (
    ARTICULATION_JSON, DAMPING_TIME_S, JOINT_FRICTION_COEF, JOINT_TYPES, MESH_DIR, MOVABLE_TYPES,
    SCHEMA_VERSION, URDF_FILE, ArticulatedJoint, ArticulatedObject, bbox_obj, link_poses,
)
from dexdata.io import atomic_dir, write_json
from dexdata.objects.repair import mass_properties


# a link without geometry (PartNet's empty "base") gets this tiny inertial so PhysX accepts it
_EMPTY_MASS_KG = 1e-3


_EMPTY_INERTIA_KG_M2 = 1e-8


_MIN_INERTIA_KG_M2 = 1e-10


def _f(x: float) -> str:
    return f"{float(x) + 0.0:.9g}"  # + 0.0 turns -0.0 into 0.0


def _fs(values) -> str:
    return " ".join(_f(v) for v in np.asarray(values, np.float64).ravel())


def _write_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    lines = [f"v {_f(x)} {_f(y)} {_f(z)}" for x, y, z in np.asarray(mesh.vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces)]
    path.write_text("# dexdata articulated\n" + "\n".join(lines) + "\n")


def _file_stems(names: Sequence[str]) -> dict[str, str]:
    """A file-safe, unique stem per link name."""
    stems: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "link"
        base, i = stem, 1
        while stem.lower() in used:
            stem, i = f"{base}_{i}", i + 1
        used.add(stem.lower())
        stems[name] = stem
    return stems


def _inertial(mesh: trimesh.Trimesh | None, density_kg_m3: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, centre of mass (3,) m in the link frame, inertia (3, 3) kg m^2 about it, link axes)."""
    if mesh is None:
        return _EMPTY_MASS_KG, np.zeros(3), np.eye(3) * _EMPTY_INERTIA_KG_M2
    props = mass_properties(mesh, 1.0, density_kg_m3)
    moments, axes = np.linalg.eigh(0.5 * (props["inertia"] + props["inertia"].T))
    inertia = axes @ np.diag(np.maximum(moments, _MIN_INERTIA_KG_M2)) @ axes.T
    return float(props["mass_kg"]), np.asarray(props["center_of_mass"], np.float64), 0.5 * (inertia + inertia.T)


def _passive_damping(joint: ArticulatedJoint, mass_kg: float, com_m: np.ndarray, inertia: np.ndarray) -> float:
    """Damping that stops the child's free motion with time constant ``DAMPING_TIME_S``:
    N m s/rad (about the axis, through the joint origin) or N s/m."""
    if joint.type == "prismatic":
        return mass_kg / DAMPING_TIME_S
    a = joint.axis_joint
    r = com_m - a * float(a @ com_m)  # centre of mass off the axis
    i_axis = float(a @ inertia @ a) + mass_kg * float(r @ r)
    return i_axis / DAMPING_TIME_S


def _check_object(obj: ArticulatedObject) -> None:
    names = [l.name for l in obj.links]
    errors = []
    if len(set(names)) != len(names):
        errors.append(f"link names are not unique: {names}")
    for j in obj.joints:
        if j.type not in JOINT_TYPES:
            errors.append(f"joint {j.name!r}: type {j.type!r} not in {JOINT_TYPES}")
        if j.parent not in names or j.child not in names:
            errors.append(f"joint {j.name!r} connects unknown links {j.parent!r} -> {j.child!r}")
    joint = next((j for j in obj.joints if j.name == obj.interactable_joint), None)
    if joint is None:
        errors.append(f"interactable joint {obj.interactable_joint!r} is not a joint")
    elif joint.type not in MOVABLE_TYPES or joint.lower is None or not joint.lower < joint.upper:
        errors.append(f"interactable joint {joint.name!r} must be revolute/prismatic with lower < upper")
    elif not (joint.lower <= obj.closed <= joint.upper and joint.lower <= obj.open_target <= joint.upper):
        errors.append(f"closed {obj.closed} / open target {obj.open_target} outside [{joint.lower}, {joint.upper}]")
    if obj.opening_sign not in (-1, 1):
        errors.append(f"opening_sign must be +1 or -1, got {obj.opening_sign}")
    if errors:
        raise ValueError(f"articulated object {obj.family!r}: " + "; ".join(errors))


def _xml_origin(parent: ET.Element, t: np.ndarray) -> None:
    rpy = Rotation.from_matrix(t[:3, :3]).as_euler("xyz") if not np.allclose(t[:3, :3], np.eye(3)) else np.zeros(3)
    ET.SubElement(parent, "origin", xyz=_fs(t[:3, 3]), rpy=_fs(rpy))


def _urdf_text(obj: ArticulatedObject, part_files: dict[str, list[str]], inertials: dict[str, tuple],
               damping: dict[str, float]) -> str:
    robot = ET.Element("robot", name=f"{obj.family}_{obj.seed}" if obj.seed is not None else obj.family)
    for link in obj.links:
        el = ET.SubElement(robot, "link", name=link.name)
        mass, com, inertia = inertials[link.name]
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fs(com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(mass))
        ET.SubElement(inertial, "inertia", ixx=_f(inertia[0, 0]), ixy=_f(inertia[0, 1]), ixz=_f(inertia[0, 2]),
                      iyy=_f(inertia[1, 1]), iyz=_f(inertia[1, 2]), izz=_f(inertia[2, 2]))
        for i, rel in enumerate(part_files[link.name]):
            col = ET.SubElement(el, "collision", name=f"{link.name}_convex_{i:03d}")
            ET.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(ET.SubElement(col, "geometry"), "mesh", filename=rel)
    for j in obj.joints:
        el = ET.SubElement(robot, "joint", name=j.name, type=j.type)
        _xml_origin(el, j.origin_parent)
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        if j.type != "fixed":
            ET.SubElement(el, "axis", xyz=_fs(j.axis_joint))
            if j.type in MOVABLE_TYPES:
                ET.SubElement(el, "limit", lower=_f(j.lower), upper=_f(j.upper), effort="100", velocity="10")
            ET.SubElement(el, "dynamics", damping=_f(damping[j.name]), friction=_f(JOINT_FRICTION_COEF))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _vec(values) -> list[float]:
    """A JSON list of floats, with rounding noise below 1e-12 set to 0."""
    v = np.asarray(values, np.float64)
    return np.where(np.abs(v) < 1e-12, 0.0, v).tolist()


def _pull_dir_obj(joint_type: str, axis_obj: np.ndarray, origin_obj: np.ndarray, handle_obj: np.ndarray,
                  sign: int) -> list[float] | None:
    """Unit direction (object frame) the handle point moves in when the joint starts to open."""
    if joint_type == "prismatic":
        v = sign * axis_obj
    else:
        v = sign * np.cross(axis_obj, handle_obj - origin_obj)
    n = float(np.linalg.norm(v))
    return _vec(v / n) if n > 1e-9 else None


def _metadata(obj: ArticulatedObject, stems: dict[str, str], part_files: dict[str, list[str]],
              inertials: dict[str, tuple], damping: dict[str, float], density_kg_m3: float,
              decomposition: dict[str, Any]) -> dict[str, Any]:
    poses = link_poses(obj.root_link, obj.joints)
    joints_meta = []
    for j in obj.joints:
        frame = poses[j.parent] @ j.origin_parent
        entry = {
            "name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
            "axis_obj": _vec(frame[:3, :3] @ j.axis_joint), "origin_obj_m": _vec(frame[:3, 3]),
            "lower": j.lower, "upper": j.upper, "initial": float(j.initial),
        }
        if j.type != "fixed":
            entry.update(damping=damping[j.name], friction_coef=JOINT_FRICTION_COEF)
        joints_meta.append(entry)
    inter = obj.joint(obj.interactable_joint)
    frame = poses[inter.parent] @ inter.origin_parent
    axis_obj, origin_obj = frame[:3, :3] @ inter.axis_joint, frame[:3, 3]
    handle = np.asarray(obj.handle_pos_obj_m, np.float64)
    links_meta = []
    for link in obj.links:
        mass, com, _ = inertials[link.name]
        links_meta.append({
            "name": link.name,
            "mesh": f"{MESH_DIR}/{stems[link.name]}.obj" if link.mesh is not None else None,
            "convex_parts": part_files[link.name],
            "geometry": link.geometry, "convex_method": link.convex_method,
            "mass_kg": mass, "com_link_m": _vec(com),
        })
    return {
        "schema_version": SCHEMA_VERSION,
        "family": obj.family,
        "seed": obj.seed,
        "source": obj.source,
        "params": obj.params,
        "urdf": URDF_FILE,
        "root_link": obj.root_link,
        "links": links_meta,
        "joints": joints_meta,
        "interactable": {
            "link": inter.child,
            "joint": inter.name,
            "type": inter.type,
            "unit": "rad" if inter.type == "revolute" else "m",
            "axis_obj": _vec(axis_obj),
            "origin_obj_m": _vec(origin_obj),
            "lower": float(inter.lower),
            "upper": float(inter.upper),
            "closed": float(obj.closed),
            "open_target": float(obj.open_target),
            "opening_sign": int(obj.opening_sign),
            "handle_pos_obj_m": _vec(handle),
            "handle_pull_dir_obj": _pull_dir_obj(inter.type, axis_obj, origin_obj, handle, obj.opening_sign),
            "handle_source": obj.handle_source,
            "damping": damping[inter.name],
            "friction_coef": JOINT_FRICTION_COEF,
        },
        "bbox_obj_m": _vec(bbox_obj(obj)),
        "density_kg_m3": float(density_kg_m3),
        "decomposition": decomposition,
    }


def write_object(obj: ArticulatedObject, out_dir: str | Path, density_kg_m3: float,
                  decomposition: dict[str, Any]) -> dict[str, Any]:
    """Write the folder (URDF, meshes, articulation.json) atomically; return the metadata."""
    _check_object(obj)
    if not (density_kg_m3 > 0.0 and np.isfinite(density_kg_m3)):
        raise ValueError(f"density_kg_m3 must be positive, got {density_kg_m3}")
    stems = _file_stems([l.name for l in obj.links])
    inertials = {l.name: _inertial(l.mesh, density_kg_m3) for l in obj.links}
    damping = {}
    for j in obj.joints:
        if j.type != "fixed":
            damping[j.name] = _passive_damping(j, *inertials[j.child])
    part_files = {l.name: [f"{MESH_DIR}/{stems[l.name]}/convex_{i:03d}.obj" for i in range(len(l.convex_parts))]
                  for l in obj.links}
    meta = _metadata(obj, stems, part_files, inertials, damping, density_kg_m3, decomposition)
    with atomic_dir(out_dir) as tmp:
        (tmp / MESH_DIR).mkdir()
        for link in obj.links:
            if link.mesh is not None:
                _write_obj(link.mesh, tmp / MESH_DIR / f"{stems[link.name]}.obj")
            if link.convex_parts:
                (tmp / MESH_DIR / stems[link.name]).mkdir()
            for part, rel in zip(link.convex_parts, part_files[link.name]):
                _write_obj(part, tmp / rel)
        (tmp / URDF_FILE).write_text(_urdf_text(obj, part_files, inertials, damping))
        write_json(tmp / ARTICULATION_JSON, meta)
    return meta


def write_articulated(spec: str | ArticulatedObject, seed: int | None, out_dir: str | Path, *,
                      density_kg_m3: float = 600.0) -> dict[str, Any]:
    """Generate (if ``spec`` is a family name) and write one articulated object folder.

    Args:
        spec: a family of :data:`ARTICULATED_FAMILIES` or an :class:`ArticulatedObject`.
        seed: the seed for a family name; for an object None or its own seed.
        out_dir: the folder to write (replaced whole, atomically).
        density_kg_m3: uniform density for link masses and inertias.

    Returns:
        The ``articulation.json`` content.
    """
    if isinstance(spec, ArticulatedObject):
        if seed is not None and spec.seed != seed:
            raise ValueError(f"seed {seed} given for an object generated with seed {spec.seed}")
        obj = spec
    elif isinstance(spec, str):
        if seed is None:
            raise ValueError(f"a seed is needed to generate family {spec!r}")
        obj = generate_articulated(spec, int(seed))
    else:
        raise TypeError(f"spec must be a family name or an ArticulatedObject, got {type(spec).__name__}")
    return write_object(obj, out_dir, density_kg_m3, {"method": obj.links[0].convex_method})
