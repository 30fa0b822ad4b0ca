"""The one URDF reader: hands (``dexdata.hands.urdf``) and articulated objects
(``dexdata.objects.articulated``) both read their files through :func:`read_urdf`.

It returns the file as written (:class:`UrdfTree`): links with their collision and visual
geometry and inertial, joints in file order with their type as written, origin, axis, limits and
mimic, and the root link; the link tree is checked (unique names, existing parent/child links, one
parent per link, one root, every link reachable). What a consumer makes of it (a hand's continuous
joints become revolute, an articulated object needs a movable joint, ...) is the consumer's.

Conventions:
- origins: ``<origin xyz rpy>`` -> (4, 4) float64, rotation :func:`dexdata.transforms.rpy_to_matrix`
  (fixed axes x, y, z); a missing ``<origin>`` is the identity;
- geometry: ``box`` (``size_m``, full edge lengths), ``sphere``, ``cylinder``, ``capsule`` (SAPIEN
  extension; ``length_m`` is the straight part) and ``mesh`` (``filename`` as written, ``scale``);
- mesh files (:func:`resolve_mesh_path`, the one ``package://`` rule): ``package://pkg/rel`` is
  searched from the URDF's folder upwards (``<folder>/pkg/rel``, ``<folder>/rel`` when the folder
  itself is named ``pkg``, ``<folder>/pkg/rel`` read as a plain relative path); ``file://abs`` and
  absolute paths are used as they are; other paths are relative to the URDF's folder.

Every problem raises :class:`dexdata.errors.DescriptionError` naming the file and the element.
Units: metres, radians, kilograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexdata.errors import DescriptionError
from dexdata.transforms import make_transform, rpy_to_matrix

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
GEOMETRY_KINDS = ("box", "sphere", "cylinder", "capsule", "mesh")


@dataclass(frozen=True)
class UrdfGeom:
    """One ``<collision>`` or ``<visual>`` shape: ``origin_link`` (4, 4) is its pose in the link frame."""

    kind: str  # one of GEOMETRY_KINDS
    origin_link: np.ndarray
    size_m: tuple[float, float, float] | None = None  # box: full edge lengths
    radius_m: float | None = None  # sphere, cylinder, capsule
    length_m: float | None = None  # cylinder, capsule (straight part)
    filename: str | None = None  # mesh: as written in the file
    mesh_path: Path | None = None  # mesh: resolved (read_urdf(check_meshes=True)), else None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # mesh


@dataclass(frozen=True)
class UrdfInertial:
    """A link's ``<inertial>``: mass (0 if absent), the inertial frame in the link frame, and the
    inertia tensor (3, 3) about the centre of mass in the inertial frame's axes (missing values are
    0; None without an ``<inertia>`` element)."""

    mass_kg: float
    origin_link: np.ndarray  # (4, 4)
    inertia_kg_m2: np.ndarray | None  # (3, 3), symmetric


@dataclass(frozen=True)
class UrdfLink:
    name: str
    collisions: tuple[UrdfGeom, ...] = ()
    visuals: tuple[UrdfGeom, ...] = ()
    inertial: UrdfInertial | None = None


@dataclass(frozen=True)
class UrdfMimic:
    """q_joint = multiplier * q_source + offset."""

    source: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` as written. ``axis`` is the unit axis in the child frame (None for fixed joints,
    whose axis is not read); ``limit`` is ``(lower, upper)`` from ``<limit>`` (a missing bound is 0)
    or None without a ``<limit>``; ``damping`` / ``friction`` from ``<dynamics>`` (None if absent)."""

    name: str
    type: str  # one of JOINT_TYPES
    parent: str
    child: str
    origin_parent: np.ndarray  # (4, 4) child frame in the parent frame at q = 0
    axis: np.ndarray | None = None
    limit: tuple[float, float] | None = None
    mimic: UrdfMimic | None = None
    damping: float | None = None
    friction: float | None = None


@dataclass
class UrdfTree:
    """A URDF file: links (file order), joints (file order), the root link and the robot's name."""

    path: Path
    name: str | None
    links: dict[str, UrdfLink]
    joints: list[UrdfJoint]
    root_link: str

    def topological_joints(self) -> list[UrdfJoint]:
        """Joints depth first from the root; the joints of one link in file order."""
        children: dict[str, list[UrdfJoint]] = {name: [] for name in self.links}
        for j in self.joints:
            children[j.parent].append(j)
        ordered: list[UrdfJoint] = []
        stack = list(reversed(children[self.root_link]))
        while stack:
            j = stack.pop()
            ordered.append(j)
            stack.extend(reversed(children[j.child]))
        return ordered


def read_xml_root(path: str | Path, kind: str, root_tag: str):
    """The root element of a description file (``kind`` "URDF"/"MJCF", expected ``root_tag``).

    Raises DescriptionError naming the file: missing, not XML, or the wrong root element.
    """
    from lxml import etree  # here: importing the reader (dexdata.physics on a GPU box) needs no lxml

    path = Path(path)
    if not path.is_file():
        raise DescriptionError(path, f"{kind} file not found")
    try:
        root = etree.parse(str(path), etree.XMLParser(remove_comments=True)).getroot()
    except etree.XMLSyntaxError as exc:
        raise DescriptionError(path, f"XML syntax error: {exc}") from None
    if root.tag != root_tag:
        raise DescriptionError(path, f"root element is <{root.tag}>, expected <{root_tag}>")
    return root


def floats(path: Path, text: str | None, n: int, what: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    """``n`` finite numbers from an attribute's text (``default`` when absent), else DescriptionError."""
    if text is None:
        if default is None:
            raise DescriptionError(path, f"{what}: missing value")
        return np.asarray(default, dtype=np.float64)
    try:
        vals = [float(p) for p in text.split()]
    except ValueError:
        raise DescriptionError(path, f"{what}: non-numeric value {text!r}") from None
    if len(vals) != n:
        raise DescriptionError(path, f"{what}: expected {n} numbers, got {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise DescriptionError(path, f"{what}: non-finite value {text!r}")
    return np.asarray(vals, dtype=np.float64)


def number(path: Path, text: str | None, what: str, default: float | None = None) -> float:
    """One finite number from an attribute's text (``default`` when absent)."""
    return float(floats(path, text, 1, what, None if default is None else (default,))[0])


def origin(path: Path, elem, what: str) -> np.ndarray:
    """(4, 4) from an optional ``<origin xyz rpy>`` child of ``elem``."""
    o = elem.find("origin") if elem is not None else None
    if o is None:
        return np.eye(4)
    xyz = floats(path, o.get("xyz"), 3, f"{what} origin xyz", (0.0, 0.0, 0.0))
    rpy = floats(path, o.get("rpy"), 3, f"{what} origin rpy", (0.0, 0.0, 0.0))
    return make_transform(rpy_to_matrix(rpy), xyz)


def resolve_mesh_path(urdf_path: str | Path, filename: str, what: str = "mesh") -> Path:
    """Resolve a URDF mesh ``filename`` to an existing file (the module docstring's rule), or raise
    DescriptionError naming the URDF, ``what`` (e.g. the link) and the places looked at."""
    urdf_path = Path(urdf_path)
    urdf_dir = urdf_path.resolve().parent
    name = filename[len("file://"):] if filename.startswith("file://") else filename
    if name.startswith("package://"):
        rest = name[len("package://"):]
        pkg, _, rel = rest.partition("/")
        for folder in [urdf_dir, *urdf_dir.parents]:
            for cand in (folder / pkg / rel, folder / rel if folder.name == pkg else None, folder / rest):
                if cand is not None and cand.is_file():
                    return cand
        raise DescriptionError(urdf_path, f"{what}: mesh file {filename!r} not found searching up from {urdf_dir}")
    cand = Path(name)
    if not cand.is_absolute():
        cand = urdf_dir / cand
    if not cand.is_file():
        raise DescriptionError(urdf_path, f"{what}: mesh file {filename!r} not found (looked at {cand})")
    return cand


def _geometry(path: Path, elem, what: str, check_meshes: bool) -> UrdfGeom:
    geom_elem = elem.find("geometry")
    if geom_elem is None or len(geom_elem) == 0:
        raise DescriptionError(path, f"{what}: <geometry> is missing or empty")
    shapes = [c for c in geom_elem if isinstance(c.tag, str)]
    if len(shapes) != 1:
        raise DescriptionError(path, f"{what}: <geometry> must hold exactly one shape")
    s = shapes[0]
    o = origin(path, elem, what)
    if s.tag == "box":
        size = floats(path, s.get("size"), 3, f"{what} box size")
        return UrdfGeom("box", o, size_m=tuple(float(v) for v in size))
    if s.tag == "sphere":
        return UrdfGeom("sphere", o, radius_m=number(path, s.get("radius"), f"{what} sphere radius"))
    if s.tag in ("cylinder", "capsule"):
        return UrdfGeom(s.tag, o, radius_m=number(path, s.get("radius"), f"{what} {s.tag} radius"),
                        length_m=number(path, s.get("length"), f"{what} {s.tag} length"))
    if s.tag == "mesh":
        filename = s.get("filename")
        if not filename:
            raise DescriptionError(path, f"{what}: <mesh> without filename")
        mesh_path = resolve_mesh_path(path, filename, what) if check_meshes else None
        scale = floats(path, s.get("scale"), 3, f"{what} mesh scale", (1.0, 1.0, 1.0))
        return UrdfGeom("mesh", o, filename=filename, mesh_path=mesh_path, scale=tuple(float(v) for v in scale))
    raise DescriptionError(path, f"{what}: unsupported geometry <{s.tag}>")


def _inertial(path: Path, elem, what: str) -> UrdfInertial:
    m = elem.find("mass")
    mass = number(path, m.get("value") if m is not None else None, f"{what} mass", 0.0)
    tensor = None
    i_el = elem.find("inertia")
    if i_el is not None:
        v = {k: number(path, i_el.get(k), f"{what} {k}", 0.0) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    return UrdfInertial(mass_kg=mass, origin_link=origin(path, elem, what), inertia_kg_m2=tensor)


def _link(path: Path, elem, check_meshes: bool, read_visuals: bool) -> UrdfLink:
    name = elem.get("name")
    cols = tuple(_geometry(path, c, f"link {name!r} collision #{i}", check_meshes)
                 for i, c in enumerate(elem.findall("collision")))
    vis = tuple(_geometry(path, v, f"link {name!r} visual #{i}", check_meshes)
                for i, v in enumerate(elem.findall("visual"))) if read_visuals else ()
    inert = elem.find("inertial")
    return UrdfLink(name, cols, vis, None if inert is None else _inertial(path, inert, f"link {name!r} inertial"))


def _joint(path: Path, elem, links: set[str]) -> UrdfJoint:
    name = elem.get("name")
    if not name:
        raise DescriptionError(path, "a <joint> has no name")
    what = f"joint {name!r}"
    kind = elem.get("type")
    if kind not in JOINT_TYPES:
        raise DescriptionError(path, f"{what}: unsupported joint type {kind!r} (supported: {', '.join(JOINT_TYPES)})")
    parent_el, child_el = elem.find("parent"), elem.find("child")
    if parent_el is None or child_el is None:
        raise DescriptionError(path, f"{what}: <parent> or <child> is missing")
    parent, child = parent_el.get("link"), child_el.get("link")
    for role, link in (("parent", parent), ("child", child)):
        if link not in links:
            raise DescriptionError(path, f"{what}: {role} link {link!r} does not exist")
    o = origin(path, elem, what)
    if kind == "fixed":
        return UrdfJoint(name, kind, parent, child, o)
    axis_el = elem.find("axis")
    axis = floats(path, axis_el.get("xyz") if axis_el is not None else None, 3, f"{what} axis", (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise DescriptionError(path, f"{what}: zero axis")
    lim_el = elem.find("limit")
    limit = None
    if lim_el is not None:
        limit = (number(path, lim_el.get("lower"), f"{what} limit lower", 0.0),
                 number(path, lim_el.get("upper"), f"{what} limit upper", 0.0))
    mimic = None
    m_el = elem.find("mimic")
    if m_el is not None:
        src = m_el.get("joint")
        if not src:
            raise DescriptionError(path, f"{what}: <mimic> without joint attribute")
        mimic = UrdfMimic(src, number(path, m_el.get("multiplier"), f"{what} mimic multiplier", 1.0),
                          number(path, m_el.get("offset"), f"{what} mimic offset", 0.0))
    dyn = elem.find("dynamics")
    damping = friction = None
    if dyn is not None:
        damping = number(path, dyn.get("damping"), f"{what} dynamics damping", 0.0)
        friction = number(path, dyn.get("friction"), f"{what} dynamics friction", 0.0)
    return UrdfJoint(name, kind, parent, child, o, axis / norm, limit, mimic, damping, friction)


def _loop(joints: list[UrdfJoint], start: str) -> str:
    """``joints 'a' -> 'b' -> 'a' form a loop``: the loop reached from link ``start`` going up its
    parent joints (each link has at most one parent joint here)."""
    parent_joint = {j.child: j for j in joints}
    seen: list[str] = []
    link = start
    while link in parent_joint and parent_joint[link].name not in seen:
        seen.append(parent_joint[link].name)
        link = parent_joint[link].parent
    if link not in parent_joint:
        return "the joints form a loop"
    cycle = seen[seen.index(parent_joint[link].name):]
    names = " -> ".join(repr(n) for n in reversed(cycle))
    return f"joints {names} form a loop (through link {link!r})"


def read_urdf(path: str | Path, *, check_meshes: bool = True, read_visuals: bool = False) -> UrdfTree:
    """Parse and check a URDF file (module docstring). ``check_meshes``: resolve every mesh file now
    (and fail if one is missing); ``read_visuals``: also read ``<visual>`` shapes."""
    path = Path(path)
    root = read_xml_root(path, "URDF", "robot")

    links: dict[str, UrdfLink] = {}
    for el in root.findall("link"):
        lname = el.get("name")
        if not lname:
            raise DescriptionError(path, "a <link> has no name")
        if lname in links:
            raise DescriptionError(path, f"link {lname!r} is defined twice")
        links[lname] = _link(path, el, check_meshes, read_visuals)
    if not links:
        raise DescriptionError(path, "no <link> elements")

    joints: list[UrdfJoint] = []
    parent_of: dict[str, str] = {}
    for el in root.findall("joint"):
        j = _joint(path, el, set(links))
        if any(j.name == k.name for k in joints):
            raise DescriptionError(path, f"joint {j.name!r} is defined twice")
        if j.child in parent_of:
            raise DescriptionError(
                path, f"joint {j.name!r}: link {j.child!r} already has parent joint {parent_of[j.child]!r} (loop)")
        parent_of[j.child] = j.name
        joints.append(j)

    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise DescriptionError(path, f"no root link: {_loop(joints, next(iter(links)))}")
        raise DescriptionError(path, f"several root links {roots}: the link tree is not connected")
    tree = UrdfTree(path=path, name=root.get("name"), links=links, joints=joints, root_link=roots[0])
    ordered = tree.topological_joints()
    reached = {tree.root_link, *(j.child for j in ordered)}
    if len(ordered) != len(joints) or len(reached) != len(links):
        missing = sorted(set(links) - reached)
        raise DescriptionError(
            path, f"links {missing} are not reachable from root {tree.root_link!r}: {_loop(joints, missing[0])}")
    for j in joints:
        if j.mimic is not None and not any(k.name == j.mimic.source for k in joints):
            raise DescriptionError(path, f"joint {j.name!r}: mimic source joint {j.mimic.source!r} does not exist")
    return tree
