"""The MuJoCo model builder: the hand's simulation URDF, the object's convex parts and the table as
one :class:`mujoco.MjSpec` (the one place that maps dexdata's scene onto MuJoCo).

* **Hand** (:func:`parse_urdf`, :func:`add_hand`): the ``sim_floating.urdf`` (or the fixed-base
  ``sim.urdf``) that SAPIEN loads, read here with the standard library's XML parser (MuJoCo's
  own URDF importer does not read ``.glb`` meshes, ManiSkill's capsules or dexdata's absolute
  paths): one body per link with the URDF's inertial (mass, centre of mass, full inertia), one
  joint per revolute / prismatic / continuous joint (a fixed joint welds its child), collision
  shapes only (box, sphere, cylinder, capsule, mesh; a mesh is read with trimesh and MuJoCo
  collides its convex hull, as PhysX does for a dynamic link). Every movable joint gets a position
  actuator (``kp``, ``kv``, a symmetric force range: the PD drive of the SAPIEN scene). Gravity off
  on every hand body (``gravcomp`` 1), hand self-collision off (``contype`` 1, ``conaffinity`` 0).
* **Object** (:func:`add_object`): a free body of its convex parts (mesh geoms), ``mass_kg``, the
  inertia of the uniform-density union of the parts' convex hulls rescaled to that mass (SAPIEN's
  ``add_convex_object``), set explicitly.
* **Table** (:func:`add_table`): a static box whose top face is z = 0.
* **Options** (:func:`set_options`): ``SimParams.timestep_s`` / ``MujocoParams.substeps`` (1600 Hz,
  the first calibration against SAPIEN; at 100 Hz the light finger links, driven by stiff PD
  drives, sink millimetres into the object in one step and the soft contacts squirt it out of the
  scripted grasp; 200 Hz also failed it, 400 Hz holds it), the implicit-in-velocity integrator
  (the drives' damping is integrated implicitly, as PhysX integrates its drives), elliptic friction
  cones (``MujocoParams.cone``), the Newton solver, multi-point convex contacts (MuJoCo's default), no automatic reset.

Contact mapping (docs/simulate.md, "The mujoco backend"): ``friction`` on every geom with
``condim`` 4 (sliding plus torsional friction ``TORSIONAL_FRICTION_M``: PhysX's patch friction
resists spin about the normal, a single MuJoCo contact point with condim 3 would not); MuJoCo
combines two geoms' friction with the maximum, PhysX's default with the average, which agree
when every material has the same coefficient (1.0 here). ``margin`` 0 (PhysX's rest offset 0:
only penetrating pairs push, and are reported): MuJoCo 3.17 adds the two geoms' margins and its
``gap`` did not make the margin band inactive (tested: a cylinder with margin = gap = 1 mm rests
1.9 mm above the table), so ``SimParams.contact_offset_m`` is not mapped; a MuJoCo contact is a
penetration of ~0.1 mm at rest, so every resting or pressing contact is within ``touch_distance_m``
(a link hovering 0.3 mm away is a touch in PhysX, not here). solref: a time constant of 2 MuJoCo
steps (the stiffest MuJoCo allows), damping ratio 2; solimp: MuJoCo's default. Every one of these
constants is a field of :class:`~dexdata.physics.mujoco.params.MujocoParams`.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams
from dexdata.physics.params import SimParams

# the contact and stepping constants are fields of MujocoParams (defaults below, overridable per
# backend); these names are the defaults, kept for readers of the module
TORSIONAL_FRICTION_M = DEFAULT_MUJOCO.torsional_friction_m  # condim 4 torsional friction [m] (a ~1 cm patch)
ROLLING_FRICTION = DEFAULT_MUJOCO.rolling_friction
CONTACT_SOLREF = DEFAULT_MUJOCO.solref  # time constant [s] (MuJoCo's default), damping ratio 2: overdamped
CONTACT_SOLIMP = DEFAULT_MUJOCO.solimp  # impedance (MuJoCo's default)
HAND_CONTYPE, HAND_CONAFFINITY = 1, 0  # hand geoms: collide with the object and table, not each other
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 1  # object and table
TABLE_HALF_SIZE_M = (1.0, 1.0, 0.05)
SUBSTEPS = DEFAULT_MUJOCO.substeps  # MuJoCo steps per SimParams time step (docs/simulate.md: 100 Hz loses the scripted grasp)
TABLE_NAME = "table"
OBJECT_NAME = "dexdata_object"
_MOVABLE = ("revolute", "prismatic", "continuous")


class UrdfError(ValueError):
    """A simulation URDF the MuJoCo builder cannot read (the message names the file)."""


@dataclass
class UrdfGeom:
    kind: str  # box, sphere, cylinder, capsule, mesh
    size: tuple[float, ...]  # MuJoCo sizes (half sizes; radius, half length)
    pos: np.ndarray
    quat_wxyz: np.ndarray
    mesh_file: Path | None = None
    mesh_scale: np.ndarray | None = None


@dataclass
class UrdfLink:
    name: str
    mass_kg: float | None
    com_m: np.ndarray
    inertial_quat_wxyz: np.ndarray
    inertia: np.ndarray | None  # ixx, iyy, izz, ixy, ixz, iyz (in the inertial frame)
    geoms: list[UrdfGeom] = field(default_factory=list)


@dataclass
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    pos: np.ndarray
    quat_wxyz: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float


@dataclass
class UrdfHand:
    """A parsed simulation URDF: links by name, joints in file order, the root link."""

    path: Path
    links: dict[str, UrdfLink]
    joints: list[UrdfJoint]
    root: str

    @property
    def movable_joints(self) -> list[UrdfJoint]:
        """Movable joints in body-tree order (the order :func:`add_hand` adds them)."""
        children: dict[str, list[UrdfJoint]] = {}
        for j in self.joints:
            children.setdefault(j.parent, []).append(j)
        out: list[UrdfJoint] = []  # depth first, children in file order

        def walk(link: str) -> None:
            for j in children.get(link, []):
                if j.kind in _MOVABLE:
                    out.append(j)
                walk(j.child)

        walk(self.root)
        return out


def _floats(text: str | None, n: int, what: str, path: Path) -> np.ndarray:
    try:
        vals = np.array([float(v) for v in (text or "").split()], np.float64)
    except ValueError:
        raise UrdfError(f"{path}: {what}: {text!r} is not {n} numbers") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise UrdfError(f"{path}: {what}: {text!r} is not {n} finite numbers")
    return vals


def _origin(elem, what: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(pos, quat wxyz) of an ``<origin>`` (URDF rpy: fixed-axis roll, pitch, yaw)."""
    o = None if elem is None else elem.find("origin")
    if o is None:
        return np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    xyz = _floats(o.get("xyz", "0 0 0"), 3, f"{what} origin xyz", path)
    rpy = _floats(o.get("rpy", "0 0 0"), 3, f"{what} origin rpy", path)
    x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()
    return xyz, np.array([w, x, y, z])


def _geom(c, link: str, path: Path) -> UrdfGeom:
    g = c.find("geometry")
    if g is None or not len(g):
        raise UrdfError(f"{path}: link {link!r}: a <collision> without a geometry")
    shape = g[0]
    pos, quat = _origin(c, f"link {link!r} collision", path)
    tag = shape.tag
    if tag == "box":
        return UrdfGeom("box", tuple(_floats(shape.get("size"), 3, f"link {link!r} box size", path) / 2), pos, quat)
    if tag == "sphere":
        return UrdfGeom("sphere", (float(_floats(shape.get("radius"), 1, f"link {link!r} radius", path)[0]),), pos, quat)
    if tag in ("cylinder", "capsule"):
        r = float(_floats(shape.get("radius"), 1, f"link {link!r} {tag} radius", path)[0])
        length = float(_floats(shape.get("length"), 1, f"link {link!r} {tag} length", path)[0])
        return UrdfGeom(tag, (r, length / 2), pos, quat)  # along local z, length = the straight part
    if tag == "mesh":
        name = shape.get("filename") or ""
        f = Path(name.removeprefix("file://"))
        if not f.is_absolute():
            f = path.parent / f
        if not f.is_file():
            raise UrdfError(f"{path}: link {link!r}: mesh file {f} is missing")
        scale = _floats(shape.get("scale", "1 1 1"), 3, f"link {link!r} mesh scale", path)
        return UrdfGeom("mesh", (), pos, quat, f, scale)
    raise UrdfError(f"{path}: link {link!r}: collision geometry <{tag}> is not supported by the MuJoCo builder")


def parse_urdf(path: str | Path) -> UrdfHand:
    """Read a dexdata simulation URDF (``dexdata.hands.sim_urdf``): links, joints, collision shapes.

    Raises:
        FileNotFoundError: the file is missing. UrdfError: it is not a URDF this builder reads (the
        message names the file and what is wrong).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the hand's simulation URDF is missing (build the hand_model step first)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise UrdfError(f"{path}: not valid XML ({e})") from None
    if root.tag != "robot":
        raise UrdfError(f"{path}: the root element is <{root.tag}>, not <robot>")
    links: dict[str, UrdfLink] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name or name in links:
            raise UrdfError(f"{path}: a link without a name or a duplicate link name {name!r}")
        inert = el.find("inertial")
        mass = inertia = None
        com, iquat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        if inert is not None:
            com, iquat = _origin(inert, f"link {name!r} inertial", path)
            m = inert.find("mass")
            mass = float(_floats(None if m is None else m.get("value"), 1, f"link {name!r} mass", path)[0])
            i = inert.find("inertia")
            if i is not None:
                inertia = np.array([float(_floats(i.get(k, "0"), 1, f"link {name!r} {k}", path)[0])
                                    for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")])
        link = UrdfLink(name, mass, com, iquat, inertia)
        link.geoms = [_geom(c, name, path) for c in el.findall("collision")]
        links[name] = link
    joints: list[UrdfJoint] = []
    children = set()
    for el in root.findall("joint"):
        name, kind = el.get("name"), el.get("type")
        parent, child = el.find("parent"), el.find("child")
        if not name or parent is None or child is None:
            raise UrdfError(f"{path}: joint {name!r} lacks a name, a parent or a child")
        p, c = parent.get("link"), child.get("link")
        if p not in links or c not in links:
            raise UrdfError(f"{path}: joint {name!r} joins unknown links {p!r} -> {c!r}")
        if kind not in (*_MOVABLE, "fixed"):
            raise UrdfError(f"{path}: joint {name!r} has type {kind!r} (the builder reads revolute, prismatic, "
                            f"continuous and fixed joints)")
        if c in children:
            raise UrdfError(f"{path}: link {c!r} is the child of two joints")
        children.add(c)
        pos, quat = _origin(el, f"joint {name!r}", path)
        ax = el.find("axis")
        axis = _floats("1 0 0" if ax is None else ax.get("xyz"), 3, f"joint {name!r} axis", path)
        lim = el.find("limit")
        lower = float(lim.get("lower", "0")) if lim is not None else 0.0
        upper = float(lim.get("upper", "0")) if lim is not None else 0.0
        joints.append(UrdfJoint(name, kind, p, c, pos, quat, axis, lower, upper))
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise UrdfError(f"{path}: expected one root link, found {roots}")
    return UrdfHand(path, links, joints, roots[0])


# -- meshes ---------------------------------------------------------------------------------------
_mesh_cache: dict[tuple, np.ndarray] = {}


def mesh_vertices(f: Path, scale: np.ndarray, urdf: Path) -> np.ndarray:
    """A mesh file's vertices (V, 3) times ``scale`` (MuJoCo collides their convex hull)."""
    st = f.stat()
    key = (str(f.resolve()), st.st_mtime_ns, st.st_size, tuple(scale))
    verts = _mesh_cache.get(key)
    if verts is None:
        try:
            mesh = trimesh.load(f, force="mesh", process=False)
        except Exception as e:  # trimesh raises many types for unreadable files
            raise UrdfError(f"{urdf}: mesh {f} cannot be read ({e})") from None
        verts = np.asarray(mesh.vertices, np.float64) * scale
        if len(verts) < 4 or not np.all(np.isfinite(verts)):
            raise UrdfError(f"{urdf}: mesh {f} has {len(verts)} vertices (need >= 4 finite ones)")
        if len(_mesh_cache) > 256:
            _mesh_cache.clear()
        _mesh_cache[key] = verts
    return verts


def hull_vertices(verts: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull (what a convex geom collides; fewer to compile)."""
    try:
        return np.asarray(trimesh.convex.convex_hull(verts).vertices, np.float64)
    except Exception:  # a flat or degenerate cloud: MuJoCo reports it at compile
        return verts


# -- spec pieces ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Drive:
    """A position actuator: stiffness, damping, symmetric force limit (SI, per joint)."""

    kp: float
    kv: float
    force_limit: float


def set_options(spec: mujoco.MjSpec, sim: SimParams, mj: MujocoParams = DEFAULT_MUJOCO) -> None:
    """Global options: the time step (``sim.timestep_s`` / ``mj.substeps``), integrator, solver,
    friction cone, gravity -z."""
    opt = spec.option
    opt.timestep = float(sim.timestep_s) / mj.substeps
    opt.gravity = [0.0, 0.0, -9.81]
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}[mj.cone]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.impratio = float(mj.impratio)
    opt.noslip_iterations = int(mj.noslip_iterations)
    # multi-point convex-convex contacts are on by default (mjDSBL_MULTICCD not set); no automatic
    # reset on a diverged state, so that the rollout sees it (non-finite state, BADQACC warning)
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # joint ranges in radians (as the URDF)
    # some hand URDFs (allegro) have principal moments that break A + B >= C; PhysX takes them,
    # MuJoCo refuses them unless it balances them (raises the moments to the nearest valid ones)
    spec.compiler.balanceinertia = True


def set_contact(geom, friction: float, sim: SimParams, contype: int, conaffinity: int,
             mj: MujocoParams = DEFAULT_MUJOCO) -> None:
    geom.friction = [float(friction), mj.torsional_friction_m, mj.rolling_friction]
    geom.condim = mj.condim
    geom.margin = mj.margin_m  # 0 by default, see the module docstring: a margin pushes from that far away
    geom.gap = 0.0
    geom.contype, geom.conaffinity = contype, conaffinity
    geom.solref = list(mj.solref)
    geom.solimp = list(mj.solimp)


def add_table(spec: mujoco.MjSpec, friction: float, sim: SimParams, mj: MujocoParams = DEFAULT_MUJOCO) -> None:
    """A static box whose top face is the plane z = 0 (geom named :data:`TABLE_NAME`)."""
    hx, hy, hz = TABLE_HALF_SIZE_M
    g = spec.worldbody.add_geom(name=TABLE_NAME, type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz],
                                pos=[0.0, 0.0, -hz])
    set_contact(g, friction, sim, WORLD_CONTYPE, WORLD_CONAFFINITY, mj)


def parts_key(parts_obj_m: Sequence[np.ndarray]) -> str:
    """A digest of an object's convex parts (a model cache key)."""
    h = hashlib.sha1()
    for v in parts_obj_m:
        a = np.ascontiguousarray(v, np.float64)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def uniform_inertia(parts_obj_m: Sequence[np.ndarray], mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass (3,), inertia about it (3, 3)) of the union of the parts' convex hulls at
    uniform density, rescaled to ``mass_kg`` (SAPIEN's ``add_convex_object``: PhysX's mass
    properties of the convex shapes at one density, then mass and inertia scaled)."""
    vols, coms, inerts = [], [], []
    for v in parts_obj_m:
        hull = trimesh.convex.convex_hull(np.asarray(v, np.float64))
        vol = float(hull.volume)
        if not vol > 0:
            continue
        vols.append(vol)
        coms.append(np.asarray(hull.center_mass, np.float64))
        inerts.append(np.asarray(hull.moment_inertia, np.float64))  # density 1, about its centre of mass
    if not vols:
        raise ValueError("the object's convex parts have no volume")
    vols_a = np.asarray(vols)
    com = (vols_a[:, None] * np.asarray(coms)).sum(0) / vols_a.sum()
    total = np.zeros((3, 3))
    for vol, c, inert in zip(vols, coms, inerts):
        d = c - com
        total += inert + vol * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return com, total * (float(mass_kg) / vols_a.sum())


def add_object(spec: mujoco.MjSpec, parts_obj_m: Sequence[np.ndarray], mass_kg: float, friction: float,
               sim: SimParams, name: str = OBJECT_NAME, free: bool = True, mj: MujocoParams = DEFAULT_MUJOCO):
    """A body of convex mesh parts (object frame = body frame) with a free joint; explicit mass
    and inertia (:func:`uniform_inertia`). Returns the body spec."""
    com, inertia = uniform_inertia(parts_obj_m, mass_kg)
    body = spec.worldbody.add_body(name=name)
    body.explicitinertial = True
    body.mass = float(mass_kg)
    body.ipos = com
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    if free:
        body.add_freejoint(name=name + "_free")
    for i, v in enumerate(parts_obj_m):
        mesh_name = f"{name}_part{i}"
        spec.add_mesh(name=mesh_name, uservert=hull_vertices(np.asarray(v, np.float64)).ravel().tolist())
        g = body.add_geom(name=mesh_name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name)
        g.mass = 0.0  # explicit inertial: the geoms add no mass (MuJoCo would otherwise need volume)
        set_contact(g, friction, sim, WORLD_CONTYPE, WORLD_CONAFFINITY, mj)
    return body


def fill_link(spec: mujoco.MjSpec, body, link: UrdfLink, urdf: Path, friction: float, sim: SimParams, contype: int,
              conaffinity: int, mj: MujocoParams, geom_prefix: str, mesh_prefix: str, mesh_count: list[int]) -> None:
    """A URDF link's inertial (explicit; none: MuJoCo's from the geoms) and collision geoms
    (``<geom_prefix><link>/<k>``; a mesh is its convex hull, named ``<mesh_prefix><n>`` with
    ``mesh_count[0]`` counting the meshes of the spec) on ``body``; the geoms are massless."""
    if link.mass_kg is not None and link.mass_kg > 0:
        body.explicitinertial = True
        body.mass = link.mass_kg
        body.ipos = link.com_m
        body.iquat = link.inertial_quat_wxyz
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia if link.inertia is not None else (1e-9, 1e-9, 1e-9, 0, 0, 0)
        body.fullinertia = [max(ixx, 1e-12), max(iyy, 1e-12), max(izz, 1e-12), ixy, ixz, iyz]
    for k, g in enumerate(link.geoms):
        name = f"{geom_prefix}{link.name}/{k}"
        if g.kind == "mesh":
            mesh_name = f"{mesh_prefix}{mesh_count[0]}"
            mesh_count[0] += 1
            verts = hull_vertices(mesh_vertices(g.mesh_file, g.mesh_scale, urdf))
            spec.add_mesh(name=mesh_name, uservert=verts.ravel().tolist())
            geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name,
                                 pos=g.pos, quat=g.quat_wxyz)
        else:
            kind = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
                    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}[g.kind]
            size = list(g.size) + [0.0] * (3 - len(g.size))
            geom = body.add_geom(name=name, type=kind, size=size, pos=g.pos, quat=g.quat_wxyz)
        geom.mass = 0.0
        set_contact(geom, friction, sim, contype, conaffinity, mj)


def add_hand(spec: mujoco.MjSpec, hand: UrdfHand, drives: Sequence[Drive], friction: float, sim: SimParams,
             self_collision: bool = False, prefix: str = "", mj: MujocoParams = DEFAULT_MUJOCO):
    """The URDF's links as bodies under a fixed base body (its pose: the model's
    ``body_pos`` / ``body_quat`` of :func:`base_body_name`), joints, collision geoms and one
    position actuator per movable joint (``drives`` in :attr:`UrdfHand.movable_joints` order).
    Returns the base body spec."""
    movable = hand.movable_joints
    if len(drives) != len(movable):
        raise ValueError(f"{hand.path}: {len(movable)} movable joints, {len(drives)} drives")
    drive_of = {j.name: d for j, d in zip(movable, drives)}
    children: dict[str, list[UrdfJoint]] = {}
    for j in hand.joints:
        children.setdefault(j.parent, []).append(j)
    conaff = 1 if self_collision else HAND_CONAFFINITY
    meshes = [0]

    def fill(body, link: UrdfLink) -> None:
        body.gravcomp = 1.0  # gravity off on the hand
        fill_link(spec, body, link, hand.path, friction, sim, HAND_CONTYPE, conaff, mj, prefix, f"{prefix}hand_mesh",
                  meshes)

    base = spec.worldbody.add_body(name=base_body_name(hand, prefix))
    fill(base, hand.links[hand.root])

    def build(parent_body, link: str) -> None:
        for j in children.get(link, []):
            child = parent_body.add_body(name=prefix + j.child, pos=j.pos, quat=j.quat_wxyz)
            fill(child, hand.links[j.child])
            if j.kind in _MOVABLE:
                jt = mujoco.mjtJoint.mjJNT_SLIDE if j.kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
                axis = j.axis / max(np.linalg.norm(j.axis), 1e-12)
                jnt = child.add_joint(name=prefix + j.name, type=jt, axis=axis)
                if j.kind != "continuous" and j.upper > j.lower:
                    jnt.range = [j.lower, j.upper]
                    jnt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                else:
                    jnt.limited = mujoco.mjtLimited.mjLIMITED_FALSE
                d = drive_of[j.name]
                act = spec.add_actuator(name=prefix + j.name, target=prefix + j.name,
                                        trntype=mujoco.mjtTrn.mjTRN_JOINT)
                act.set_to_position(kp=float(d.kp), kv=float(d.kv))
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-float(d.force_limit), float(d.force_limit)]
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            build(child, j.child)

    build(base, hand.root)
    if self_collision:
        # PhysX never collides a link with its parent; MuJoCo's parent filter skips a body welded
        # to the world (the fixed base), so every parent-child pair is excluded explicitly
        for j in hand.joints:
            spec.add_exclude(bodyname1=prefix + j.parent, bodyname2=prefix + j.child)
    return base


def base_body_name(hand: UrdfHand, prefix: str = "") -> str:
    """The body of the URDF's root link (fixed to the world; its pose is the hand's base pose)."""
    return prefix + hand.root


def compile_spec(spec: mujoco.MjSpec, what: str) -> mujoco.MjModel:
    """``spec.compile()``, a MuJoCo error re-raised as ValueError naming ``what`` (a file, an object)."""
    try:
        return spec.compile()
    except ValueError as e:
        raise ValueError(f"{what}: MuJoCo cannot compile the model: {e}") from None


def pose_to_pos_quat(pose_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pos (3,), quat wxyz (4,)) of a (4, 4) pose."""
    pose = np.asarray(pose_world, np.float64)
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    return pose[:3, 3].copy(), np.array([w, x, y, z])
