"""Object-only trials of the mujoco backend: :func:`settle` (a stable-pose candidate dropped on the
table). The 6-direction grasp test is not built yet (issue #14)."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.rollout import warning_text
from dexdata.physics.params import SimParams, StableParams
from dexdata.physics.tasks import rotation_angle_deg


def settle(parts_obj_m: Sequence[np.ndarray], transform_table: np.ndarray, params: StableParams,
           sim: SimParams) -> tuple[float, float]:
    """Drop the object in the given pose on the table (SAPIEN's ``settle``: ``table_margin_m``
    above it, ``settle_time_s``, friction ``static_friction``; MuJoCo has one coefficient);
    (centre-of-mass travel [m], rotation [deg]), inf for a diverged state or a MuJoCo warning."""
    spec = mujoco.MjSpec()
    mjm.set_options(spec, sim)
    mjm.add_table(spec, params.static_friction, sim)
    mjm.add_object(spec, parts_obj_m, params.object_mass_kg, params.static_friction, sim)
    m = mjm.compile_spec(spec, "settle object")
    d = mujoco.MjData(m)
    start = np.asarray(transform_table, np.float64).copy()
    start[2, 3] += params.table_margin_m
    pos, quat = mjm.pose_to_pos_quat(start)
    d.qpos[:7] = np.concatenate([pos, quat])
    mujoco.mj_forward(m, d)
    body = m.body(mjm.OBJECT_NAME).id
    com0, q0 = d.xipos[body].copy(), d.xquat[body].copy()
    for _ in range(int(round(params.settle_time_s / sim.timestep_s)) * mjm.SUBSTEPS):
        mujoco.mj_step(m, d)
    com1, q1 = d.xipos[body].copy(), d.xquat[body].copy()
    if warning_text(d) is not None or not (np.all(np.isfinite(com1)) and np.all(np.isfinite(q1))):
        return float("inf"), float("inf")
    travel = com1 - com0
    travel[2] += params.table_margin_m  # the initial drop is not motion of a stable pose
    return float(np.linalg.norm(travel)), rotation_angle_deg(q0, q1)
