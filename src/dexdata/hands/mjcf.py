"""MuJoCo MJCF -> :class:`~dexdata.hands.model.HandModel` (collision geometry only).

What is read:

* ``<compiler>``: ``angle`` (radian/degree, MuJoCo's default is degree), ``meshdir``/``assetdir``,
  ``eulerseq``.
* ``<default>`` classes with nesting (a class inherits its parent's values) and ``class`` /
  ``childclass`` resolution as MuJoCo does it (element ``class`` > nearest ``childclass`` of an
  enclosing body/frame > ``main``).
* ``<asset><mesh>``: ``name`` (defaults to the file stem), ``file``, ``scale`` (also from the class).
* ``<body>``: ``pos`` and orientation (``quat`` w x y z, ``axisangle``, ``euler``, ``xyaxes``,
  ``zaxis``); ``<frame>`` elements are composed into their children's poses.
* ``<joint>``: ``hinge`` -> revolute, ``slide`` -> prismatic, with ``axis``, ``pos`` and ``range``
  (a joint without a range gets [-pi, pi] or [-1, 1] m). A nonzero joint ``pos`` is handled
  exactly: the joint frame sits at the anchor, and a fixed joint with the opposite offset (to a
  dummy link ``<body>__<joint>``) restores the body frame, so every link named after a body is that
  body's frame. Bodies with several joints are chained through dummy links ``<body>__<joint>``
  in MuJoCo's order. ``<freejoint>`` / ``type="free"`` are ignored (the body becomes a fixed
  base); ``ball`` joints are rejected.
* ``<geom>``: only collision geoms (``contype`` and ``conaffinity`` not both 0, after defaults);
  box (size = half extents), sphere, capsule and cylinder (size = radius, half-length, or
  ``fromto``), mesh (vertices as in the file, scaled, placed at the geom frame, which is where
  MuJoCo shows them). Other types raise.
* ``<inertial>``: mass, pos/orientation, ``diaginertia`` or ``fullinertia``.

Ignored (documented, by design): fixed tendons, equality constraints (so every hinge is an
independent joint), actuators, sensors, contact exclusions, sites, ``ref``/``springref``.
A single top-level body with no joint (or a free joint) becomes the root link; otherwise a link
named ``world`` is the root. Every problem raises :class:`~dexdata.errors.HandDescriptionError`
naming the file and the body/joint/geom.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dexdata.errors import HandDescriptionError
from dexdata.hands.model import (
    Geom,
    HandModel,
    Joint,
    Link,
)
from dexdata.transforms import axis_angle_to_matrix, make_transform, quat_wxyz_to_matrix
from dexdata.urdf import read_xml_root

class _Ctx:
    def __init__(self, path: Path, root):
        self.path = path
        comp = root.find("compiler")
        comp_attrs = dict(comp.attrib) if comp is not None else {}
        for extra in root.findall("compiler")[1:]:
            comp_attrs.update(extra.attrib)
        angle = comp_attrs.get("angle", "degree")
        if angle not in ("degree", "radian"):
            raise HandDescriptionError(path, f"<compiler angle={angle!r}>: expected degree or radian")
        self.angle_scale = math.pi / 180.0 if angle == "degree" else 1.0
        self.eulerseq = comp_attrs.get("eulerseq", "xyz")
        base = path.resolve().parent
        assetdir = comp_attrs.get("assetdir")
        meshdir = comp_attrs.get("meshdir", assetdir)
        self.meshdir = base / meshdir if meshdir else base
        self.defaults: dict[str, dict[str, dict[str, str]]] = {}
        self.meshes: dict[str, tuple[str, tuple[float, float, float]]] = {}

    def err(self, reason: str) -> HandDescriptionError:
        return HandDescriptionError(self.path, reason)

    def floats(self, text: str | None, what: str, n: int | None = None) -> np.ndarray | None:
        if text is None:
            return None
        try:
            vals = np.array([float(v) for v in text.split()], dtype=np.float64)
        except ValueError:
            raise self.err(f"{what}: non-numeric value {text!r}") from None
        if n is not None and len(vals) != n:
            raise self.err(f"{what}: expected {n} numbers, got {text!r}")
        if not np.all(np.isfinite(vals)):
            raise self.err(f"{what}: non-finite value {text!r}")
        return vals

    def attrs(self, elem, cls: str) -> dict[str, str]:
        """Attributes of ``elem`` after applying the default class (element class > ``cls``)."""
        name = elem.get("class", cls)
        if name not in self.defaults:
            raise self.err(f"<{elem.tag} name={elem.get('name')!r}>: unknown default class {name!r}")
        out = dict(self.defaults[name].get(elem.tag, {}))
        out.update({k: v for k, v in elem.attrib.items() if k != "class"})
        return out

    def rotation(self, attrs: dict[str, str], what: str) -> np.ndarray:
        """(3, 3) orientation from quat / axisangle / euler / xyaxes / zaxis (first present)."""
        if "quat" in attrs:
            q = self.floats(attrs["quat"], f"{what} quat", 4)
            if np.linalg.norm(q) < 1e-12:
                raise self.err(f"{what}: zero quaternion")
            return quat_wxyz_to_matrix(q)
        if "axisangle" in attrs:
            a = self.floats(attrs["axisangle"], f"{what} axisangle", 4)
            return axis_angle_to_matrix(a[:3], a[3] * self.angle_scale)
        if "euler" in attrs:
            e = self.floats(attrs["euler"], f"{what} euler", 3) * self.angle_scale
            rot = np.eye(3)
            for ch, ang in zip(self.eulerseq, e):
                axis = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}.get(ch.lower())
                if axis is None:
                    raise self.err(f"<compiler eulerseq={self.eulerseq!r}>: bad axis letter {ch!r}")
                r = axis_angle_to_matrix(axis, ang)
                rot = rot @ r if ch.islower() else r @ rot  # lower case: intrinsic (rotating axes)
            return rot
        if "xyaxes" in attrs:
            v = self.floats(attrs["xyaxes"], f"{what} xyaxes", 6)
            x = v[:3] / np.linalg.norm(v[:3])
            y = v[3:] - x * (x @ v[3:])
            y = y / np.linalg.norm(y)
            return np.stack([x, y, np.cross(x, y)], axis=1)
        if "zaxis" in attrs:
            z = self.floats(attrs["zaxis"], f"{what} zaxis", 3)
            z = z / np.linalg.norm(z)
            ref = np.array([0.0, 0.0, 1.0])
            c = np.cross(ref, z)
            s = np.linalg.norm(c)
            if s < 1e-12:
                return np.eye(3) if z[2] > 0 else axis_angle_to_matrix([1, 0, 0], math.pi)
            return axis_angle_to_matrix(c / s, math.atan2(s, ref @ z))
        return np.eye(3)

    def pose(self, attrs: dict[str, str], what: str) -> np.ndarray:
        pos = self.floats(attrs.get("pos"), f"{what} pos", 3)
        return make_transform(self.rotation(attrs, what), pos if pos is not None else np.zeros(3))


def _read_defaults(ctx: _Ctx, elem, parent: dict[str, dict[str, str]] | None, top: bool) -> None:
    name = elem.get("class", "main" if top else None)
    if name is None:
        raise ctx.err("a nested <default> has no class attribute")
    table = {tag: dict(v) for tag, v in (parent or {}).items()}
    for child in elem:
        if not isinstance(child.tag, str) or child.tag == "default":
            continue
        table.setdefault(child.tag, {}).update(child.attrib)
    ctx.defaults[name] = table
    for child in elem.findall("default"):
        _read_defaults(ctx, child, table, top=False)


def _read_meshes(ctx: _Ctx, root) -> None:
    for asset in root.findall("asset"):
        for m in asset.findall("mesh"):
            a = ctx.attrs(m, "main")
            file = a.get("file")
            if not file:
                raise ctx.err(f"<mesh name={a.get('name')!r}>: no file attribute (only file meshes are supported)")
            name = a.get("name") or Path(file).stem
            p = Path(file)
            if not p.is_absolute():
                p = ctx.meshdir / p
            if not p.is_file():
                raise ctx.err(f"mesh {name!r}: file {file!r} not found (looked at {p})")
            scale = ctx.floats(a.get("scale"), f"mesh {name!r} scale", 3)
            ctx.meshes[name] = (str(p), tuple(float(s) for s in (scale if scale is not None else (1, 1, 1))))


def _geom(ctx: _Ctx, elem, cls: str, frame_body: np.ndarray, body: str, idx: int) -> Geom | None:
    a = ctx.attrs(elem, cls)
    what = f"body {body!r} geom {a.get('name') or '#' + str(idx)}"
    contype = int(float(a.get("contype", "1")))
    conaffinity = int(float(a.get("conaffinity", "1")))
    if contype == 0 and conaffinity == 0:
        return None
    kind = a.get("type", "sphere")
    # MuJoCo reads a partial ``size`` over the class default: "0.004" on a default "0.01 0.02 0.03"
    # gives 0.004 0.02 0.03
    size = ctx.floats(a.get("size"), f"{what} size")
    size = np.zeros(0) if size is None else size
    cls_name = elem.get("class", cls)
    default_size = ctx.floats(ctx.defaults[cls_name].get("geom", {}).get("size"), f"{what} default size")
    if elem.get("size") is not None and default_size is not None and len(default_size) > len(size):
        size = np.concatenate([size, default_size[len(size) :]])
    fromto = ctx.floats(a.get("fromto"), f"{what} fromto", 6)
    if fromto is not None and kind in ("capsule", "cylinder", "box"):
        p0, p1 = fromto[:3], fromto[3:]
        d = p1 - p0
        half = 0.5 * float(np.linalg.norm(d))
        if half < 1e-12:
            raise ctx.err(f"{what}: degenerate fromto")
        # MuJoCo points the geom z axis from ``to`` towards ``from`` (minimal rotation from z)
        rot = ctx.rotation({"zaxis": " ".join(repr(float(v)) for v in -d)}, what)
        origin = frame_body @ make_transform(rot, 0.5 * (p0 + p1))
    else:
        origin = frame_body @ ctx.pose(a, what)
        half = None

    def need(n: int) -> None:
        if len(size) < n:
            raise ctx.err(f"{what}: type {kind} needs {n} size values, got {a.get('size')!r}")

    if kind == "box":
        if fromto is not None:
            need(2)
            return Geom("box", origin, half_extents_m=(float(size[0]), float(size[1]), half))
        need(3)
        return Geom("box", origin, half_extents_m=tuple(float(s) for s in size[:3]))
    if kind == "sphere":
        need(1)
        return Geom("sphere", origin, radius_m=float(size[0]))
    if kind in ("capsule", "cylinder"):
        if half is None:
            need(2)
            half = float(size[1])
        else:
            need(1)
        return Geom(kind, origin, radius_m=float(size[0]), length_m=2.0 * half)
    if kind == "mesh":
        mname = a.get("mesh")
        if mname is None:
            raise ctx.err(f"{what}: mesh geom without mesh attribute")
        if mname not in ctx.meshes:
            raise ctx.err(f"{what}: mesh asset {mname!r} is not defined")
        mpath, scale = ctx.meshes[mname]
        return Geom("mesh", origin, mesh_path=mpath, mesh_scale=scale)
    raise ctx.err(f"{what}: unsupported collision geom type {kind!r}")


def _inertial(ctx: _Ctx, elem, cls: str, frame_body: np.ndarray, body: str):
    a = ctx.attrs(elem, cls)
    what = f"body {body!r} inertial"
    pose = frame_body @ ctx.pose(a, what)
    mass = float(ctx.floats(a.get("mass", "0"), f"{what} mass", 1)[0])
    tensor = np.zeros((3, 3))
    if "diaginertia" in a:
        tensor = np.diag(ctx.floats(a["diaginertia"], f"{what} diaginertia", 3))
    elif "fullinertia" in a:
        f = ctx.floats(a["fullinertia"], f"{what} fullinertia", 6)  # ixx iyy izz ixy ixz iyz
        tensor = np.array([[f[0], f[3], f[4]], [f[3], f[1], f[5]], [f[4], f[5], f[2]]])
    rot = pose[:3, :3]
    t = rot @ tensor @ rot.T
    return mass, tuple(float(v) for v in pose[:3, 3]), (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])


class _Builder:
    def __init__(self, ctx: _Ctx):
        self.ctx = ctx
        self.links: dict[str, Link] = {}
        self.joints: list[Joint] = []
        self.body_count = 0

    def add_link(self, link: Link) -> None:
        if link.name in self.links:
            raise self.ctx.err(f"link/body name {link.name!r} is used twice")
        self.links[link.name] = link

    def collect(
        self, elem, cls: str, frame_body: np.ndarray, body: str, geoms: list, inertial: list, bodies: list, world=False
    ):
        """Walk the direct content of a body (descending into <frame>), gathering items.

        ``world``: the content of <worldbody> (static geoms there are ignored).
        """
        for child in elem:
            if not isinstance(child.tag, str):
                continue
            if child.tag in ("geom", "inertial") and world:
                continue
            if child.tag == "geom":
                g = _geom(self.ctx, child, cls, frame_body, body, len(geoms))
                if g is not None:
                    geoms.append(g)
            elif child.tag == "inertial":
                inertial.append(_inertial(self.ctx, child, cls, frame_body, body))
            elif child.tag == "body":
                bodies.append((child, cls, frame_body))
            elif child.tag == "frame":
                fa = {k: v for k, v in child.attrib.items() if k != "childclass"}
                sub = frame_body @ self.ctx.pose(fa, f"body {body!r} frame")
                self.collect(child, child.get("childclass", cls), sub, body, geoms, inertial, bodies, world)
            elif child.tag in ("joint", "freejoint") and elem.tag == "frame":
                raise self.ctx.err(f"body {body!r}: a joint inside a <frame> is not supported")
            elif child.tag in ("include", "replicate", "composite", "flexcomp", "attach"):
                raise self.ctx.err(f"body {body!r}: <{child.tag}> is not supported")

    def body(self, elem, parent_link: str | None, pose_parent: np.ndarray, cls_outer: str, allow_free: bool):
        ctx = self.ctx
        self.body_count += 1
        cls = elem.get("childclass", cls_outer)
        if cls not in ctx.defaults:
            raise ctx.err(f"body {elem.get('name')!r}: unknown childclass {cls!r}")
        name = elem.get("name") or f"body{self.body_count}"
        battrs = {k: v for k, v in elem.attrib.items() if k not in ("childclass", "class")}
        pose_parent = pose_parent @ ctx.pose(battrs, f"body {name!r}")

        joints = []
        for j in elem:
            if not isinstance(j.tag, str):
                continue
            if j.tag == "freejoint":
                if not allow_free:
                    raise ctx.err(f"body {name!r}: a free joint is only supported on a top-level body")
                continue
            if j.tag == "joint":
                a = ctx.attrs(j, cls)
                jtype = a.get("type", "hinge")
                jname = a.get("name") or f"{name}_joint{len(joints)}"
                if jtype == "free":
                    if not allow_free:
                        raise ctx.err(f"joint {jname!r}: a free joint is only supported on a top-level body")
                    continue
                if jtype not in ("hinge", "slide"):
                    raise ctx.err(f"joint {jname!r} in body {name!r}: unsupported joint type {jtype!r}")
                joints.append((jname, jtype, a))

        geoms: list[Geom] = []
        inertial: list = []
        bodies: list = []
        self.collect(elem, cls, np.eye(4), name, geoms, inertial, bodies)
        mass, com, inertia = inertial[0] if inertial else (0.0, (0.0, 0.0, 0.0), (0.0,) * 6)
        self.add_link(Link(name=name, geoms=tuple(geoms), mass_kg=mass, com_link=com, inertia_link=inertia))

        if parent_link is not None:
            self.chain(name, parent_link, pose_parent, joints)
        for child, ccls, frame in bodies:
            self.body(child, name, frame, ccls, allow_free=False)
        return name

    def chain(self, body: str, parent_link: str, pose_parent: np.ndarray, joints: list) -> None:
        """Joints from ``parent_link`` to ``body``, through dummy links when needed."""
        ctx = self.ctx
        if not joints:
            self.joints.append(Joint(f"{body}__fixed", "fixed", parent_link, body, pose_parent, np.zeros(3)))
            return
        cur_parent, pending = parent_link, pose_parent
        for i, (jname, jtype, a) in enumerate(joints):
            what = f"joint {jname!r} in body {body!r}"
            anchor = ctx.floats(a.get("pos", "0 0 0"), f"{what} pos", 3)
            axis = ctx.floats(a.get("axis", "0 0 1"), f"{what} axis", 3)
            norm = float(np.linalg.norm(axis))
            if norm < 1e-12:
                raise ctx.err(f"{what}: zero axis")
            axis = axis / norm
            if jtype == "slide":
                anchor = np.zeros(3)
            rng = ctx.floats(a.get("range"), f"{what} range", 2)
            limited = a.get("limited", "auto")
            if rng is None or limited == "false":
                lower, upper = (-math.pi, math.pi) if jtype == "hinge" else (-1.0, 1.0)
            else:
                scale = ctx.angle_scale if jtype == "hinge" else 1.0
                lower, upper = float(rng[0] * scale), float(rng[1] * scale)
                if lower > upper:
                    raise ctx.err(f"{what}: range lower {lower} > upper {upper}")
            last = i == len(joints) - 1
            needs_dummy = (not last) or np.linalg.norm(anchor) > 0.0
            child = f"{body}__{jname}" if needs_dummy else body
            if needs_dummy:
                self.add_link(Link(name=child))
            kind = "revolute" if jtype == "hinge" else "prismatic"
            origin = pending @ make_transform(pos=anchor)
            self.joints.append(Joint(jname, kind, cur_parent, child, origin, axis, lower, upper))
            cur_parent = child
            pending = make_transform(pos=-anchor)  # body frame relative to this joint's frame
        if cur_parent != body:
            self.joints.append(Joint(f"{body}__offset", "fixed", cur_parent, body, pending, np.zeros(3)))


def parse_mjcf(path: str | Path, name: str | None = None) -> HandModel:
    """Parse a MuJoCo MJCF file into a :class:`HandModel` (see the module docstring).

    ``actuated`` defaults to every hinge/slide joint in topological order. Raises
    HandDescriptionError naming the file and the body/joint/geom at fault.
    """
    path = Path(path)
    root = read_xml_root(path, "MJCF", "mujoco")
    if root.find(".//include") is not None:
        raise HandDescriptionError(path, "<include> is not supported: merge the included file first")
    ctx = _Ctx(path, root)
    ctx.defaults["main"] = {}
    for d in root.findall("default"):
        _read_defaults(ctx, d, ctx.defaults.get("main"), top=True)
    _read_meshes(ctx, root)

    world = root.find("worldbody")
    if world is None:
        raise HandDescriptionError(path, "no <worldbody>")
    builder = _Builder(ctx)
    top: list = []
    builder.collect(world, "main", np.eye(4), "world", [], [], top, world=True)
    if not top:
        raise HandDescriptionError(path, "no <body> under <worldbody>")

    def attached_to_world(elem) -> bool:
        for j in elem:
            if j.tag == "joint":
                a = ctx.attrs(j, elem.get("childclass", "main"))
                if a.get("type", "hinge") != "free":
                    return True
        return False

    if len(top) == 1 and not attached_to_world(top[0][0]):
        elem, cls, _frame = top[0]
        root_link = builder.body(elem, None, np.eye(4), cls, allow_free=True)
    else:
        root_link = "world"
        builder.add_link(Link(name="world"))
        for elem, cls, frame in top:
            builder.body(elem, "world", frame, cls, allow_free=True)

    # topological order: depth first from the root
    children: dict[str, list[Joint]] = {l: [] for l in builder.links}
    for j in builder.joints:
        children[j.parent].append(j)
    ordered: list[Joint] = []
    stack = list(reversed(children[root_link]))
    while stack:
        j = stack.pop()
        ordered.append(j)
        stack.extend(reversed(children[j.child]))
    names = [j.name for j in ordered]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise HandDescriptionError(path, f"joint names used twice: {sorted(dup)}")
    return HandModel(
        name=name or root.get("model") or path.stem,
        source_path=str(path),
        root_link=root_link,
        links=builder.links,
        joints=ordered,
        actuated=[j.name for j in ordered if j.kind != "fixed"],
    )
