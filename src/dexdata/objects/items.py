"""Scene items: the (object, scale, stable pose) units every grasp stage works on, read from the asset
stage's object folders (:mod:`dexdata.objects.folders`), and the table they rest on.

A table-top item is the object resting in one of its checked stable poses on the table (the table's
top is the plane z = 0 of the world); a free-space item is the object at the origin. The seed stage,
trajectory planning, simulation, generation and evaluation all select items with
:func:`shard_items`, so they agree on what a shard holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import trimesh

from dexdata.objects import folders


TABLE_HALF_EXTENTS_M = (0.5, 0.5, 0.01)


@dataclass(frozen=True)
class Item:
    """One (object, scale, pose) whose grasps are optimised together."""

    object_id: str
    scale_m: float
    pose_id: int
    mesh_world: trimesh.Trimesh  # object posed in the world frame, metres
    object_pos_world: np.ndarray  # (3,)
    object_quat_wxyz_world: np.ndarray  # (4,)


def table_mesh() -> trimesh.Trimesh:
    """The table as a scene mesh: a thin box whose top face is z = 0."""
    box = trimesh.creation.box(extents=2 * np.asarray(TABLE_HALF_EXTENTS_M))
    box.apply_translation([0, 0, -TABLE_HALF_EXTENTS_M[2]])
    return box


def shard_items(object_dirs: list[Path], scales_m: list[float], scene: str, poses_per_scale: int) -> list[Item]:
    """The items of a shard: accepted objects, the configured scales, their first stable poses."""
    items = []
    for d in object_dirs:
        prep = folders.read_status(d / "prepared", "prepared")
        stable = folders.read_status(d / "stable", "stable")
        if prep["status"] != "ok" or stable["status"] != "ok":
            continue
        unit = folders.load_unit_mesh(d / "prepared")
        poses = pq.read_table(d / "stable" / folders.POSES_FILE).to_pylist()
        for scale in scales_m:
            if scene == "free":
                mesh = unit.copy()
                mesh.apply_scale(scale)
                items.append(Item(prep["object_id"], float(scale), -1, mesh, np.zeros(3), np.array([1.0, 0, 0, 0])))
                continue
            good = [p for p in poses if p["scale_m"] == scale and p["stable"]][:poses_per_scale]
            for p in good:
                t = np.eye(4)
                w, x, y, z = p["quat_wxyz_table"]
                t[:3, :3] = trimesh.transformations.quaternion_matrix([w, x, y, z])[:3, :3]
                t[:3, 3] = p["pos_table_m"]
                mesh = unit.copy()
                mesh.apply_scale(scale)
                mesh.apply_transform(t)
                items.append(Item(prep["object_id"], float(scale), int(p["pose_id"]), mesh,
                                  np.asarray(p["pos_table_m"], float), np.asarray(p["quat_wxyz_table"], float)))
    return items
