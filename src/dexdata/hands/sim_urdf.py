"""Export a :class:`HandModel` as a URDF that SAPIEN 3 loads safely (collision only).

* no ``<visual>`` (SAPIEN needs Vulkan to build visuals);
* no ``<mimic>`` tags (SAPIEN 3.0.3 turns them into stiff tendons that go NaN on CPU): mimic
  joints become ordinary revolute/prismatic joints whose values are set from software
  (:meth:`HandKinematics.full_joint_values`);
* locked joints become ``fixed`` joints whose origin includes the locked value;
* every link gets a valid inertial: a link with neither mass nor inertia (a frame, such as a
  fingertip frame) gets ``DEFAULT_MASS_KG`` and a small sphere-like inertia (``model.json`` lists them
  as ``massless_links``), principal moments below ``_MIN_INERTIA`` are raised to it; a negative mass,
  a mass of 0 with an inertia, and a mass with an inertia that is not positive definite (zero
  included) raise HandDescriptionError naming the link (:mod:`dexdata.hands.validate` reports them
  before any job);
* capsules and cylinders: the model (like URDF) has them along local z; SAPIEN's loader rotates
  its x-aligned PhysX shapes by 90 deg about y, so they land on z: origins are written unchanged
  and ``length`` is the straight part (SAPIEN uses length / 2 as the half height);
* meshes are referenced by absolute path, or copied into ``mesh_dir`` when given;
* ``floating=True`` adds a fixed base link ``FLOATING_BASE_LINK`` and six joints
  ``FLOATING_JOINT_NAMES`` (prismatic x, y, z along the base axes, then revolute x, y, z about the
  rotating axes: ``R = Rx(a) Ry(b) Rz(c)``) ending at the hand's root link; see
  :func:`dexdata.hands.kinematics.floating_root_values`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from lxml import etree

from dexdata.errors import HandDescriptionError
from dexdata.hands.floating import FLOATING_BASE_LINK, FLOATING_JOINT_NAMES  # noqa: F401 (re-exported)
from dexdata.hands.model import HandModel, joint_motion
from dexdata.transforms import matrix_to_rpy

FLOATING_TRANSLATION_LIMIT_M = 10.0
FLOATING_ROTATION_LIMIT_RAD = 2.0 * np.pi
DEFAULT_MASS_KG = 1e-3
_MIN_INERTIA = 1e-9


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=np.float64).ravel())


def _origin(parent, transform: np.ndarray) -> None:
    etree.SubElement(parent, "origin", xyz=_fmt(transform[:3, 3]), rpy=_fmt(matrix_to_rpy(transform[:3, :3])))


def _inertial(parent, mass: float, com, inertia, where: tuple[str, str] | None = None) -> None:
    """``<inertial>`` of a link; ``where``: (description file, link name) for the error of a bad one."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    path, link = where or ("<dummy>", parent.get("name"))
    if mass < 0.0 or (mass == 0.0 and np.any(tensor)):
        raise HandDescriptionError(path, f"link {link!r}: mass {mass} kg with inertia {inertia} (not a body)")
    eigs = np.linalg.eigvalsh(tensor)
    if mass == 0.0:  # a frame: neither mass nor inertia
        mass = DEFAULT_MASS_KG
    elif eigs.min() <= 0.0:
        raise HandDescriptionError(
            path, f"link {link!r}: inertia is not positive definite (mass {mass} kg, principal moments {eigs})")
    if eigs.min() <= _MIN_INERTIA:
        # a frame, or a tiny positive moment: a 1 cm sphere of the same mass, plus the tensor
        tensor = tensor + np.eye(3) * max(0.4 * mass * 0.01**2, _MIN_INERTIA)
    el = etree.SubElement(parent, "inertial")
    etree.SubElement(el, "origin", xyz=_fmt(com), rpy="0 0 0")
    etree.SubElement(el, "mass", value=repr(float(mass)))
    etree.SubElement(
        el,
        "inertia",
        ixx=repr(float(tensor[0, 0])),
        iyy=repr(float(tensor[1, 1])),
        izz=repr(float(tensor[2, 2])),
        ixy=repr(float(tensor[0, 1])),
        ixz=repr(float(tensor[0, 2])),
        iyz=repr(float(tensor[1, 2])),
    )


def _dummy_link(robot, name: str) -> None:
    link = etree.SubElement(robot, "link", name=name)
    _inertial(link, 0.0, (0.0, 0.0, 0.0), (0.0,) * 6)  # a frame: DEFAULT_MASS_KG


def write_sim_urdf(model: HandModel, path: str | Path, floating: bool, mesh_dir: str | Path | None = None) -> Path:
    """Write ``model`` as a SAPIEN-ready URDF at ``path`` (see the module docstring); return the path.

    Joint and link names are the model's (SAPIEN may order them differently: map by name). The
    joints SAPIEN sees as active are the model's movable joints minus the locked ones, plus the six
    floating joints when ``floating``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh_dir = None if mesh_dir is None else Path(mesh_dir)
    copied: dict[str, str] = {}

    def mesh_ref(src: str) -> str:
        src_path = Path(src).resolve()
        if not src_path.is_file():
            raise HandDescriptionError(model.source_path, f"mesh file {src} does not exist")
        if mesh_dir is None:
            return str(src_path)
        if str(src_path) not in copied:
            mesh_dir.mkdir(parents=True, exist_ok=True)
            dst = mesh_dir / f"{len(copied):03d}_{src_path.name}"
            shutil.copyfile(src_path, dst)
            copied[str(src_path)] = str(dst.resolve())
        return copied[str(src_path)]

    robot = etree.Element("robot", name=model.name)
    if floating:
        _dummy_link(robot, FLOATING_BASE_LINK)
        chain_links = [FLOATING_BASE_LINK] + [n.replace("_joint", "_link") for n in FLOATING_JOINT_NAMES[:-1]]
        for name in chain_links[1:]:
            _dummy_link(robot, name)
        axes = ("1 0 0", "0 1 0", "0 0 1") * 2
        for i, jname in enumerate(FLOATING_JOINT_NAMES):
            prismatic = i < 3
            child = chain_links[i + 1] if i + 1 < len(chain_links) else model.root_link
            j = etree.SubElement(robot, "joint", name=jname, type="prismatic" if prismatic else "revolute")
            etree.SubElement(j, "parent", link=chain_links[i])
            etree.SubElement(j, "child", link=child)
            etree.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
            etree.SubElement(j, "axis", xyz=axes[i])
            lim = FLOATING_TRANSLATION_LIMIT_M if prismatic else FLOATING_ROTATION_LIMIT_RAD
            etree.SubElement(j, "limit", lower=repr(-lim), upper=repr(lim), effort="1000", velocity="10")

    for link in model.links.values():
        el = etree.SubElement(robot, "link", name=link.name)
        _inertial(el, link.mass_kg, link.com_link, link.inertia_link, (model.source_path, link.name))
        for geom in link.geoms:
            col = etree.SubElement(el, "collision")
            _origin(col, np.asarray(geom.origin_link))
            g = etree.SubElement(col, "geometry")
            if geom.kind == "box":
                etree.SubElement(g, "box", size=_fmt(2.0 * np.asarray(geom.half_extents_m)))
            elif geom.kind == "sphere":
                etree.SubElement(g, "sphere", radius=repr(float(geom.radius_m)))
            elif geom.kind in ("capsule", "cylinder"):
                etree.SubElement(g, geom.kind, radius=repr(float(geom.radius_m)), length=repr(float(geom.length_m)))
            elif geom.kind == "mesh":
                etree.SubElement(g, "mesh", filename=mesh_ref(geom.mesh_path), scale=_fmt(geom.mesh_scale))
            else:
                raise HandDescriptionError(model.source_path, f"link {link.name!r}: unknown geom kind {geom.kind!r}")

    for joint in model.joints:
        locked = joint.name in model.locked
        kind = "fixed" if locked else joint.kind
        origin = np.asarray(joint.origin_parent, dtype=np.float64)
        if locked:
            origin = origin @ joint_motion(joint, model.locked[joint.name])
        el = etree.SubElement(robot, "joint", name=joint.name, type=kind)
        etree.SubElement(el, "parent", link=joint.parent)
        etree.SubElement(el, "child", link=joint.child)
        _origin(el, origin)
        if kind != "fixed":
            etree.SubElement(el, "axis", xyz=_fmt(joint.axis_child))
            etree.SubElement(
                el, "limit", lower=repr(float(joint.lower)), upper=repr(float(joint.upper)), effort="100", velocity="10"
            )

    tree = etree.ElementTree(robot)
    tree.write(str(path), pretty_print=True, xml_declaration=True, encoding="utf-8")
    return path
