"""Articulated objects (``dexdata.objects.articulated`` folders) in a SAPIEN scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sapien

from dexdata.objects.articulated import read_articulation


def load_articulated(scene, folder: str | Path, pose=None, *, material=None, damping: float | None = None,
                     friction_coef: float | None = None):
    """Load an articulated-object folder into a physics-only SAPIEN scene, root fixed.

    The URDF is collision-only (convex parts per link), so nothing needs a renderer. Every movable
    joint gets its passive damping (a zero-stiffness drive) and friction from articulation.json
    (``damping`` / ``friction_coef`` override them for all joints) and its initial value (the
    interactable joint closed).

    Args:
        scene: a ``sapien.Scene`` (e.g. from :func:`dexdata.physics.sapien.scene.make_scene`).
        folder: the object folder.
        pose: the object frame in the world (``sapien.Pose``); default identity (resting on a table
            top at z = 0).
        material: a ``sapien.physx.PhysxMaterial`` for every collision shape (default SAPIEN's).

    Returns:
        (articulation, interactable joint): ``PhysxArticulation``, ``PhysxArticulationJoint``.
    """
    folder = Path(folder)
    meta = read_articulation(folder)
    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    if material is not None:
        loader.set_material(material.static_friction, material.dynamic_friction, material.restitution)
    try:
        art = loader.load(str(folder / meta["urdf"]))
    except Exception as e:  # noqa: BLE001 - the SAPIEN loader raises plain exceptions
        raise ValueError(f"{folder / meta['urdf']}: SAPIEN could not load it: {e}") from e
    if art is None:
        raise ValueError(f"{folder / meta['urdf']}: SAPIEN loaded no articulation")
    art.set_root_pose(pose if pose is not None else sapien.Pose())
    by_name = {j["name"]: j for j in meta["joints"]}
    q = []
    for joint in art.get_active_joints():
        entry = by_name[joint.name]
        c = float(entry["damping"] if damping is None else damping)
        joint.set_drive_properties(0.0, c)
        joint.set_friction(float(entry["friction_coef"] if friction_coef is None else friction_coef))
        q.append(float(entry["initial"]))
    art.set_qpos(np.asarray(q, np.float32))
    art.set_qvel(np.zeros(len(q), np.float32))
    target = art.find_joint_by_name(meta["interactable"]["joint"])
    if target is None:
        raise ValueError(f"{folder}: joint {meta['interactable']['joint']!r} not found in the loaded articulation")
    return art, target
