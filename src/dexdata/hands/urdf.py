"""URDF -> :class:`~dexdata.hands.model.HandModel` (collision geometry only).

The file is read by :func:`dexdata.urdf.read_urdf` (the one URDF reader, shared with articulated
objects: its ``package://`` rule, its checks, :class:`~dexdata.errors.DescriptionError`); this
module turns it into a hand model. Only ``<collision>`` elements are used (``<visual>`` is ignored).
``continuous`` joints become revolute joints with limits [-pi, pi]; revolute and prismatic joints
need a ``<limit>`` with lower <= upper. Every problem raises
:class:`~dexdata.errors.DescriptionError` (``HandDescriptionError``) naming the file and the joint
or link.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dexdata.errors import HandDescriptionError
from dexdata.hands.model import Geom, HandModel, Joint, Link, Mimic
from dexdata.urdf import UrdfGeom, UrdfJoint, UrdfLink, read_urdf


def _geom(g: UrdfGeom, check_meshes: bool) -> Geom:
    if g.kind == "box":
        return Geom("box", g.origin_link, half_extents_m=tuple(float(v) for v in np.asarray(g.size_m) / 2.0))
    if g.kind == "sphere":
        return Geom("sphere", g.origin_link, radius_m=g.radius_m)
    if g.kind in ("cylinder", "capsule"):
        return Geom(g.kind, g.origin_link, radius_m=g.radius_m, length_m=g.length_m)
    mesh_path = str(g.mesh_path) if check_meshes else g.filename
    return Geom("mesh", g.origin_link, mesh_path=mesh_path, mesh_scale=g.scale)


def _link(link: UrdfLink, check_meshes: bool) -> Link:
    mass, com, inertia = 0.0, (0.0, 0.0, 0.0), (0.0,) * 6
    if link.inertial is not None:
        origin = link.inertial.origin_link
        mass = link.inertial.mass_kg
        if link.inertial.inertia_kg_m2 is not None:
            rot = origin[:3, :3]
            t = rot @ link.inertial.inertia_kg_m2 @ rot.T  # inertia about the COM, axes of the link frame
            inertia = (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])
        com = tuple(float(v) for v in origin[:3, 3])
    return Link(name=link.name, geoms=tuple(_geom(g, check_meshes) for g in link.collisions), mass_kg=mass,
                com_link=com, inertia_link=tuple(float(v) for v in inertia))


def _joint(path: Path, j: UrdfJoint) -> Joint:
    if j.type == "fixed":
        return Joint(j.name, "fixed", j.parent, j.child, j.origin_parent, np.zeros(3))
    kind = j.type
    if kind == "continuous":
        lower, upper = -math.pi, math.pi
        kind = "revolute"
    else:
        if j.limit is None:
            raise HandDescriptionError(path, f"joint {j.name!r}: <limit> is required for a {kind} joint")
        lower, upper = j.limit
        if lower > upper:
            raise HandDescriptionError(path, f"joint {j.name!r}: limit lower {lower} > upper {upper}")
    mimic = None if j.mimic is None else Mimic(j.mimic.source, j.mimic.multiplier, j.mimic.offset)
    return Joint(j.name, kind, j.parent, j.child, j.origin_parent, j.axis, lower, upper, mimic)


def parse_urdf(path: str | Path, name: str | None = None, check_meshes: bool = True) -> HandModel:
    """Parse a URDF file into a :class:`HandModel` rooted at the URDF's single root link.

    ``actuated`` defaults to every movable joint without a mimic tag, in topological order.
    ``check_meshes``: resolve mesh files to absolute paths (and fail if missing); with False the
    file names are kept as written. Raises DescriptionError naming the file and the joint/link.
    """
    path = Path(path)
    tree = read_urdf(path, check_meshes=check_meshes)
    links = {lname: _link(link, check_meshes) for lname, link in tree.links.items()}
    ordered = [_joint(path, j) for j in tree.topological_joints()]
    actuated = [j.name for j in ordered if j.kind != "fixed" and j.mimic is None]
    return HandModel(
        name=name or tree.name or path.stem,
        source_path=str(path),
        root_link=tree.root_link,
        links=links,
        joints=ordered,
        actuated=actuated,
    )
