"""URDF -> :class:`~dexdata.hands.model.HandModel` (own parser, collision geometry only).

Only ``<collision>`` elements are read (``<visual>`` is ignored). Supported geometry: box, sphere,
cylinder, capsule (SAPIEN extension; ``length`` = straight part) and mesh. Mesh file names are
resolved relative to the URDF folder; ``package://pkg/rel`` and ``file://`` forms are resolved by
searching upwards from the URDF folder. ``continuous`` joints become revolute joints with limits
[-pi, pi]. Every problem raises :class:`~dexdata.errors.HandDescriptionError` naming the file and
the joint or link.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dexdata.errors import HandDescriptionError
from dexdata.hands.model import (
    Geom, HandModel, Joint, Link, Mimic, make_transform, read_description_root, rpy_to_matrix,
)


def _floats(path: Path, text: str | None, n: int, what: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise HandDescriptionError(path, f"{what}: missing value")
        return np.asarray(default, dtype=np.float64)
    parts = text.split()
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise HandDescriptionError(path, f"{what}: non-numeric value {text!r}") from None
    if len(vals) != n:
        raise HandDescriptionError(path, f"{what}: expected {n} numbers, got {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise HandDescriptionError(path, f"{what}: non-finite value {text!r}")
    return np.asarray(vals, dtype=np.float64)


def _float(path: Path, text: str | None, what: str, default: float | None = None) -> float:
    return float(_floats(path, text, 1, what, None if default is None else (default,))[0])


def _origin(path: Path, elem, what: str) -> np.ndarray:
    """(4, 4) from an optional ``<origin xyz rpy>`` child of ``elem``."""
    o = elem.find("origin") if elem is not None else None
    if o is None:
        return np.eye(4)
    xyz = _floats(path, o.get("xyz"), 3, f"{what} origin xyz", (0.0, 0.0, 0.0))
    rpy = _floats(path, o.get("rpy"), 3, f"{what} origin rpy", (0.0, 0.0, 0.0))
    return make_transform(rpy_to_matrix(rpy), xyz)


def resolve_mesh_path(urdf_path: Path, filename: str) -> Path:
    """Resolve a URDF mesh ``filename`` to an existing file, or raise HandDescriptionError.

    ``package://pkg/rel``: for each folder from the URDF's upwards, try ``<folder>/pkg/rel``,
    ``<folder>/rel`` (when the folder itself is named ``pkg``) and ``<folder>/rel``. ``file://abs``
    and absolute paths are used as they are; other paths are relative to the URDF folder.
    """
    urdf_dir = urdf_path.resolve().parent
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg, _, rel = rest.partition("/")
        for folder in [urdf_dir, *urdf_dir.parents]:
            for cand in (folder / pkg / rel, folder / rel if folder.name == pkg else None, folder / rest):
                if cand is not None and cand.is_file():
                    return cand
        raise HandDescriptionError(urdf_path, f"mesh {filename!r} not found searching up from {urdf_dir}")
    cand = Path(filename)
    if not cand.is_absolute():
        cand = urdf_dir / cand
    if not cand.is_file():
        raise HandDescriptionError(urdf_path, f"mesh file {filename!r} not found (looked at {cand})")
    return cand


def _geometry(path: Path, geom_elem, origin: np.ndarray, what: str, check_meshes: bool) -> Geom:
    if geom_elem is None or len(geom_elem) == 0:
        raise HandDescriptionError(path, f"{what}: <geometry> is missing or empty")
    shapes = [c for c in geom_elem if isinstance(c.tag, str)]
    if len(shapes) != 1:
        raise HandDescriptionError(path, f"{what}: <geometry> must hold exactly one shape")
    s = shapes[0]
    if s.tag == "box":
        size = _floats(path, s.get("size"), 3, f"{what} box size")
        return Geom("box", origin, half_extents_m=tuple(float(v) for v in size / 2.0))
    if s.tag == "sphere":
        return Geom("sphere", origin, radius_m=_float(path, s.get("radius"), f"{what} sphere radius"))
    if s.tag in ("cylinder", "capsule"):
        return Geom(
            s.tag,
            origin,
            radius_m=_float(path, s.get("radius"), f"{what} {s.tag} radius"),
            length_m=_float(path, s.get("length"), f"{what} {s.tag} length"),
        )
    if s.tag == "mesh":
        filename = s.get("filename")
        if not filename:
            raise HandDescriptionError(path, f"{what}: <mesh> without filename")
        if check_meshes:
            mesh_path = str(resolve_mesh_path(path, filename))
        else:
            mesh_path = filename
        scale = _floats(path, s.get("scale"), 3, f"{what} mesh scale", (1.0, 1.0, 1.0))
        return Geom("mesh", origin, mesh_path=mesh_path, mesh_scale=tuple(float(v) for v in scale))
    raise HandDescriptionError(path, f"{what}: unsupported geometry <{s.tag}>")


def _link(path: Path, elem, check_meshes: bool) -> Link:
    name = elem.get("name")
    geoms = []
    for i, col in enumerate(elem.findall("collision")):
        what = f"link {name!r} collision #{i}"
        geoms.append(_geometry(path, col.find("geometry"), _origin(path, col, what), what, check_meshes))
    mass, com, inertia = 0.0, (0.0, 0.0, 0.0), (0.0,) * 6
    inert = elem.find("inertial")
    if inert is not None:
        what = f"link {name!r} inertial"
        origin = _origin(path, inert, what)
        m = inert.find("mass")
        mass = _float(path, m.get("value") if m is not None else None, f"{what} mass", 0.0)
        i_el = inert.find("inertia")
        if i_el is not None:
            vals = {k: _float(path, i_el.get(k), f"{what} {k}", 0.0) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
            tensor = np.array(
                [
                    [vals["ixx"], vals["ixy"], vals["ixz"]],
                    [vals["ixy"], vals["iyy"], vals["iyz"]],
                    [vals["ixz"], vals["iyz"], vals["izz"]],
                ]
            )
            rot = origin[:3, :3]
            t = rot @ tensor @ rot.T  # inertia about the COM, axes of the link frame
            inertia = (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])
        com = tuple(float(v) for v in origin[:3, 3])
    return Link(name=name, geoms=tuple(geoms), mass_kg=mass, com_link=com, inertia_link=tuple(float(v) for v in inertia))


def _joint(path: Path, elem, links: set[str]) -> Joint:
    name = elem.get("name")
    if not name:
        raise HandDescriptionError(path, "a <joint> has no name")
    what = f"joint {name!r}"
    kind = elem.get("type")
    if kind not in ("revolute", "continuous", "prismatic", "fixed"):
        raise HandDescriptionError(path, f"{what}: unsupported joint type {kind!r}")
    parent_el, child_el = elem.find("parent"), elem.find("child")
    if parent_el is None or child_el is None:
        raise HandDescriptionError(path, f"{what}: <parent> or <child> is missing")
    parent, child = parent_el.get("link"), child_el.get("link")
    for role, link in (("parent", parent), ("child", child)):
        if link not in links:
            raise HandDescriptionError(path, f"{what}: {role} link {link!r} does not exist")
    origin = _origin(path, elem, what)
    if kind == "fixed":
        return Joint(name, "fixed", parent, child, origin, np.zeros(3))
    axis_el = elem.find("axis")
    axis = _floats(path, axis_el.get("xyz") if axis_el is not None else None, 3, f"{what} axis", (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise HandDescriptionError(path, f"{what}: zero axis")
    axis = axis / norm
    lim = elem.find("limit")
    if kind == "continuous":
        lower, upper = -math.pi, math.pi
        kind = "revolute"
    else:
        if lim is None:
            raise HandDescriptionError(path, f"{what}: <limit> is required for a {kind} joint")
        lower = _float(path, lim.get("lower"), f"{what} limit lower", 0.0)
        upper = _float(path, lim.get("upper"), f"{what} limit upper", 0.0)
        if lower > upper:
            raise HandDescriptionError(path, f"{what}: limit lower {lower} > upper {upper}")
    mimic = None
    m_el = elem.find("mimic")
    if m_el is not None:
        src = m_el.get("joint")
        if not src:
            raise HandDescriptionError(path, f"{what}: <mimic> without joint attribute")
        mimic = Mimic(
            source=src,
            multiplier=_float(path, m_el.get("multiplier"), f"{what} mimic multiplier", 1.0),
            offset=_float(path, m_el.get("offset"), f"{what} mimic offset", 0.0),
        )
    return Joint(name, kind, parent, child, origin, axis, lower, upper, mimic)


def parse_urdf(path: str | Path, name: str | None = None, check_meshes: bool = True) -> HandModel:
    """Parse a URDF file into a :class:`HandModel` rooted at the URDF's single root link.

    ``actuated`` defaults to every movable joint without a mimic tag, in topological order.
    ``check_meshes``: resolve mesh files to absolute paths (and fail if missing); with False the
    file names are kept as written. Raises HandDescriptionError naming the file and the joint/link.
    """
    path = Path(path)
    root = read_description_root(path, "URDF", "robot")

    links: dict[str, Link] = {}
    for el in root.findall("link"):
        lname = el.get("name")
        if not lname:
            raise HandDescriptionError(path, "a <link> has no name")
        if lname in links:
            raise HandDescriptionError(path, f"link {lname!r} is defined twice")
        links[lname] = _link(path, el, check_meshes)
    if not links:
        raise HandDescriptionError(path, "no <link> elements")

    raw_joints: list[Joint] = []
    seen_names: set[str] = set()
    parent_of: dict[str, str] = {}
    for el in root.findall("joint"):
        j = _joint(path, el, set(links))
        if j.name in seen_names:
            raise HandDescriptionError(path, f"joint {j.name!r} is defined twice")
        seen_names.add(j.name)
        if j.child in parent_of:
            raise HandDescriptionError(
                path, f"joint {j.name!r}: link {j.child!r} already has parent joint {parent_of[j.child]!r} (loop)"
            )
        parent_of[j.child] = j.name
        raw_joints.append(j)

    roots = [l for l in links if l not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise HandDescriptionError(path, "no root link: the joints form a loop")
        raise HandDescriptionError(path, f"several root links {roots}: the link tree is not connected")
    root_link = roots[0]

    # topological order: depth first from the root; a link's joints in file order
    children: dict[str, list[Joint]] = {l: [] for l in links}
    for j in raw_joints:
        children[j.parent].append(j)
    ordered: list[Joint] = []
    reached = {root_link}
    stack = list(reversed(children[root_link]))
    while stack:
        j = stack.pop()
        ordered.append(j)
        reached.add(j.child)
        stack.extend(reversed(children[j.child]))
    if len(ordered) != len(raw_joints) or len(reached) != len(links):
        missing = sorted(set(links) - reached)
        raise HandDescriptionError(path, f"links {missing} are not reachable from root {root_link!r} (loop)")

    joint_names = {j.name for j in ordered}
    for j in ordered:
        if j.mimic is not None:
            if j.mimic.source not in joint_names:
                raise HandDescriptionError(path, f"joint {j.name!r}: mimic source joint {j.mimic.source!r} does not exist")
    actuated = [j.name for j in ordered if j.kind != "fixed" and j.mimic is None]
    return HandModel(
        name=name or root.get("name") or path.stem,
        source_path=str(path),
        root_link=root_link,
        links=links,
        joints=ordered,
        actuated=actuated,
    )
