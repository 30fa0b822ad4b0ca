"""Stable-pose checks in SAPIEN: a candidate resting pose dropped onto a static table."""

from __future__ import annotations

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from dexdata.physics.params import SimParams, StableParams
from dexdata.physics.sapien.scene import add_convex_object, add_table, make_scene
from dexdata.physics.tasks import rotation_angle_deg


def settle(
    parts_obj_m: list[np.ndarray], transform_table: np.ndarray, params: StableParams, sim: SimParams,
) -> tuple[float, float]:
    """Drop the object in the given pose; return (centre-of-mass travel m, rotation deg)."""
    scene = make_scene(sim)
    material = sapien.physx.PhysxMaterial(params.static_friction, params.dynamic_friction, 0.0)
    add_table(scene, material)
    start = transform_table.copy()
    start[2, 3] += params.table_margin_m
    x, y, z, w = Rotation.from_matrix(start[:3, :3]).as_quat()
    pose = sapien.Pose(p=start[:3, 3].astype(np.float32), q=np.array([w, x, y, z], np.float32))
    body = add_convex_object(scene, parts_obj_m, material, params.object_mass_kg, pose)

    def com_and_quat():
        p = body.entity_pose * body.cmass_local_pose
        return np.asarray(p.p, np.float64), np.asarray(body.entity_pose.q, np.float64)

    com0, q0 = com_and_quat()
    for _ in range(int(round(params.settle_time_s / sim.timestep_s))):
        scene.step()
    com1, q1 = com_and_quat()
    if not (np.all(np.isfinite(com1)) and np.all(np.isfinite(q1))):
        return float("inf"), float("inf")
    # the initial drop of table_margin_m is not motion of a stable pose
    travel = com1 - com0
    travel[2] += params.table_margin_m
    return float(np.linalg.norm(travel)), rotation_angle_deg(q0, q1)
