"""Articulated objects (``dexdata.objects.articulated`` folders) in a MuJoCo model: :func:`add_articulated`.

The same object SAPIEN loads (:func:`dexdata.physics.sapien.articulated.load_articulated`): the
folder's collision-only ``mobility.urdf`` (read with :func:`dexdata.physics.mujoco.model.parse_urdf`),
one body per link with the URDF's inertial, the root link welded to the world at the object's
pose, one hinge or slide joint per movable joint with its range, every collision mesh a convex
geom (MuJoCo collides the hull, as PhysX does for a convex shape).

Joint damping and friction (docs/simulate.md, "Articulated objects in MuJoCo"): SAPIEN gives each
joint a zero-stiffness drive with ``damping`` (N s/m or N m s/rad) and PhysX's joint friction
*coefficient* (``friction_coef``, dimensionless: the friction force is the coefficient times the
joint's constraint force). MuJoCo's ``damping`` is the same viscous term; MuJoCo has no
coefficient friction, only a constant ``frictionloss`` (N or N m), so the coefficient is mapped to
``friction_coef`` x the weight of the links the joint carries (the constraint force of a joint at
rest; 1 m lever for a hinge): 0.01 x 0.95 kg x 9.81 = 0.09 N for the procedural drawer, against its
4.8 N s/m damping. Links of the object collide with the hand and the table, and with each other
except parent-child pairs (PhysX skips those; MuJoCo's own parent filter does not act on the root,
which is welded to the world, so the pairs are excluded explicitly); the root and the table are
both static and never collide.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams
from dexdata.physics.params import SimParams

ARTICULATED_PREFIX = "art/"  # body, joint and geom names of the object's links
GRAVITY_M_S2 = 9.81


def link_body_name(link: str) -> str:
    """The MuJoCo body name of an object link."""
    return ARTICULATED_PREFIX + link


def _subtree_mass_kg(urdf: mjm.UrdfHand, link: str) -> float:
    """Mass of ``link`` and every link below it [kg]."""
    children: dict[str, list[str]] = {}
    for j in urdf.joints:
        children.setdefault(j.parent, []).append(j.child)
    total, todo = 0.0, [link]
    while todo:
        n = todo.pop()
        total += float(urdf.links[n].mass_kg or 0.0)
        todo.extend(children.get(n, []))
    return total


def add_articulated(spec: mujoco.MjSpec, folder: str | Path, meta: dict[str, Any], friction: float,
                    sim: SimParams, mj: MujocoParams = DEFAULT_MUJOCO) -> mjm.UrdfHand:
    """Add the object of ``folder`` (``meta``: its ``articulation.json``) to ``spec``: the root body
    :func:`link_body_name` of ``meta['root_link']`` welded to the world at the identity pose (move
    it with the model's ``body_pos`` / ``body_quat``), its links, joints, convex geoms. Returns the
    parsed URDF.

    Raises:
        FileNotFoundError: the URDF is missing. UrdfError: the URDF cannot be read (names the
        file). ValueError: a joint of ``articulation.json`` is not in the URDF.
    """
    folder = Path(folder)
    urdf = mjm.parse_urdf(folder / meta["urdf"])
    by_name = {j["name"]: j for j in meta["joints"]}
    children: dict[str, list[mjm.UrdfJoint]] = {}
    for j in urdf.joints:
        children.setdefault(j.parent, []).append(j)
    meshes = [0]

    def fill(body, link: mjm.UrdfLink) -> None:
        mjm.fill_link(spec, body, link, urdf.path, friction, sim, mjm.WORLD_CONTYPE, mjm.WORLD_CONAFFINITY, mj,
                      ARTICULATED_PREFIX, f"{ARTICULATED_PREFIX}mesh", meshes)

    root = spec.worldbody.add_body(name=link_body_name(urdf.root))
    fill(root, urdf.links[urdf.root])

    def build(parent_body, link: str) -> None:
        for j in children.get(link, []):
            child = parent_body.add_body(name=link_body_name(j.child), pos=j.pos, quat=j.quat_wxyz)
            fill(child, urdf.links[j.child])
            if j.kind in ("revolute", "prismatic", "continuous"):
                entry = by_name.get(j.name)
                if entry is None:
                    raise ValueError(f"{urdf.path}: joint {j.name!r} is not listed in {folder / 'articulation.json'}")
                jt = mujoco.mjtJoint.mjJNT_SLIDE if j.kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
                axis = j.axis / max(np.linalg.norm(j.axis), 1e-12)
                jnt = child.add_joint(name=ARTICULATED_PREFIX + j.name, type=jt, axis=axis)
                if j.kind != "continuous" and j.upper > j.lower:
                    jnt.range = [j.lower, j.upper]
                    jnt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                else:
                    jnt.limited = mujoco.mjtLimited.mjLIMITED_FALSE
                jnt.damping = [float(entry["damping"]), 0.0, 0.0]  # linear term (MuJoCo 3.17: a polynomial)
                jnt.frictionloss = float(entry["friction_coef"]) * _subtree_mass_kg(urdf, j.child) * GRAVITY_M_S2
            build(child, j.child)

    build(root, urdf.root)
    for j in urdf.joints:
        spec.add_exclude(bodyname1=link_body_name(j.parent), bodyname2=link_body_name(j.child))
    return urdf
