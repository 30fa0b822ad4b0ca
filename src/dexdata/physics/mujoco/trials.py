"""The mujoco backend's trials: :func:`settle` (a stable-pose candidate dropped on the table) and
:class:`MujocoGraspTest` (the 6-direction grasp test)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from dexdata.hands.folders import SIM_URDF
from dexdata.physics.cache import hand_model, remember

from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams
from dexdata.physics.mujoco.rollout import warning_text
from dexdata.physics.params import SimParams, SimTestParams, StableParams
from dexdata.physics.tasks import grasp_test_joints, rotation_angle_deg
from dexdata.physics.types import GRAVITY_DIRECTIONS, SimTestResult


def settle(parts_obj_m: Sequence[np.ndarray], transform_table: np.ndarray, params: StableParams,
           sim: SimParams, mj: MujocoParams = DEFAULT_MUJOCO) -> tuple[float, float]:
    """Drop the object in the given pose on the table (SAPIEN's ``settle``: ``table_margin_m``
    above it, ``settle_time_s``, friction ``static_friction``; MuJoCo has one coefficient);
    (centre-of-mass travel [m], rotation [deg]), inf for a diverged state or a MuJoCo warning."""
    spec = mujoco.MjSpec()
    mjm.set_options(spec, sim, mj)
    mjm.add_table(spec, params.static_friction, sim, mj)
    mjm.add_object(spec, parts_obj_m, params.object_mass_kg, params.static_friction, sim, mj=mj)
    m = mjm.compile_spec(spec, "settle object")
    d = mujoco.MjData(m)
    start = np.asarray(transform_table, np.float64).copy()
    start[2, 3] += params.table_margin_m
    pos, quat = mjm.pose_to_pos_quat(start)
    d.qpos[:7] = np.concatenate([pos, quat])
    mujoco.mj_forward(m, d)
    body = m.body(mjm.OBJECT_NAME).id
    com0, q0 = d.xipos[body].copy(), d.xquat[body].copy()
    for _ in range(int(round(params.settle_time_s / sim.timestep_s)) * mj.substeps):
        mujoco.mj_step(m, d)
    com1, q1 = d.xipos[body].copy(), d.xquat[body].copy()
    if warning_text(d) is not None or not (np.all(np.isfinite(com1)) and np.all(np.isfinite(q1))):
        return float("inf"), float("inf")
    travel = com1 - com0
    travel[2] += params.table_margin_m  # the initial drop is not motion of a stable pose
    return float(np.linalg.norm(travel)), rotation_angle_deg(q0, q1)


class MujocoGraspTest:
    """The six-direction test of one hand's grasps in MuJoCo (SAPIEN's ``GraspSimulator``: the
    fixed-base ``sim.urdf``, squeeze targets from :func:`dexdata.physics.tasks.squeeze_targets`,
    drives ``SimTestParams`` stiffness / damping / force limit, hand self-collision on (as SAPIEN's,
    parent-child pairs filtered), the object gravity-free, a settle
    of ``settle_time_s``, then each direction's constant acceleration on the object's centre of
    mass for ``test_time_s``; no table).

    Every trial (the settle, each direction) runs on a fresh ``MjData`` started from the grasp or
    the settled state (joint positions, object pose, zero velocities), on a model compiled once per
    object geometry, so a label depends on its grasp only.
    """

    def __init__(self, model_dir: str | Path, params: SimTestParams | None = None, sim: SimParams | None = None,
                 mujoco: MujocoParams | None = None):
        self.params = params or SimTestParams()
        self.sim = sim or SimParams()
        self.mj = mujoco or DEFAULT_MUJOCO
        self.urdf = Path(model_dir) / SIM_URDF
        if not self.urdf.is_file():
            raise FileNotFoundError(f"{self.urdf}: the hand's simulation URDF is missing (build the hand assets first)")
        self.spec, self.model, self.kin = hand_model(Path(model_dir), self.urdf)
        self.hand = mjm.parse_urdf(self.urdf)
        names = [j.name for j in self.hand.movable_joints]
        col = {n: i for i, n in enumerate(self.kin.joint_names)}
        missing = [n for n in names if n not in col]
        if missing:
            raise ValueError(f"hand {self.spec.name!r}: sim.urdf joints {missing} are not movable joints of the model")
        self.joint_names = names
        self._to_full = np.array([col[n] for n in names], dtype=np.int64)
        p = self.params
        self.drives = [mjm.Drive(p.stiffness, p.damping, p.force_limit)] * len(names)
        self._models: dict[str, tuple] = {}

    def build_spec(self, parts_obj_m: Sequence[np.ndarray]) -> mujoco.MjSpec:
        """The test's spec: options, the fixed-base hand (self-collision on, as SAPIEN's test hand:
        a URDF without SRDF, only parent-child pairs filtered) and the gravity-free object."""
        spec = mujoco.MjSpec()
        mjm.set_options(spec, self.sim, self.mj)
        mjm.add_hand(spec, self.hand, self.drives, self.params.friction, self.sim, self_collision=True, mj=self.mj)
        body = mjm.add_object(spec, parts_obj_m, self.params.object_mass_kg, self.params.friction, self.sim,
                              mj=self.mj)
        body.gravcomp = 1.0  # gravity off on the object: the test's acceleration replaces it
        return spec

    def to_model_order(self, values_full: np.ndarray) -> np.ndarray:
        """Full joint values (the kinematics' order) -> the model's movable-joint order."""
        return np.asarray(values_full)[self._to_full]

    def compiled(self, parts_obj_m: Sequence[np.ndarray]):
        """(the compiled model for these parts, (base body, object body, object qpos address, joint
        qpos addresses, actuators)), cached per parts digest."""
        key = mjm.parts_key(parts_obj_m)
        hit = self._models.get(key)
        if hit is None:
            spec = self.build_spec(parts_obj_m)
            m = mjm.compile_spec(spec, f"{self.urdf} with a grasped object")
            ids = (m.body(mjm.base_body_name(self.hand)).id, m.body(mjm.OBJECT_NAME).id,
                   int(m.jnt_qposadr[m.joint(mjm.OBJECT_NAME + "_free").id]),
                   np.array([m.jnt_qposadr[m.joint(n).id] for n in self.joint_names], np.int64),
                   np.array([m.actuator(n).id for n in self.joint_names], np.int64))
            hit = remember(self._models, key, (m, ids))
        return hit

    def test(self, root_world: np.ndarray, q_actuated: np.ndarray, object_world: np.ndarray,
             parts_obj_m: Sequence[np.ndarray]) -> SimTestResult:
        """The six-direction test of one grasp (arguments as SAPIEN's ``GraspSimulator.test``)."""
        t0 = time.perf_counter()
        p = self.params
        full_q, full_t = grasp_test_joints(self.kin, self.spec.name, q_actuated, p, parts_obj_m)
        qpos0, targets = full_q[self._to_full], full_t[self._to_full]
        m, (base, obj, oq, qadr, act) = self.compiled(parts_obj_m)
        m.body_pos[base], m.body_quat[base] = mjm.pose_to_pos_quat(np.asarray(root_world, np.float64))
        pos, quat = mjm.pose_to_pos_quat(np.asarray(object_world, np.float64))

        def trial(hand_q, obj_qpos, acc, seconds):
            d = mujoco.MjData(m)
            d.qpos[qadr] = hand_q
            d.qpos[oq:oq + 7] = obj_qpos
            d.ctrl[act] = targets
            mujoco.mj_forward(m, d)
            com0 = d.xipos[obj].copy()
            if acc is not None:
                d.xfrc_applied[obj, :3] = p.object_mass_kg * acc  # at the centre of mass
            for _ in range(int(round(seconds / self.sim.timestep_s)) * self.mj.substeps):
                mujoco.mj_step(m, d)
            ok = warning_text(d) is None and np.all(np.isfinite(d.qpos))
            return d, com0, ok

        d, com0, ok = trial(qpos0, np.concatenate([pos, quat]), None, p.settle_time_s)
        settle_travel = float(np.linalg.norm(d.xipos[obj] - com0)) if ok else float("inf")
        hand_s, obj_s = d.qpos[qadr].copy(), d.qpos[oq:oq + 7].copy()
        holds = np.zeros(6, dtype=bool)
        travel = np.full(6, np.inf)
        for k, direction in enumerate(GRAVITY_DIRECTIONS):
            if not ok:
                break  # a diverged settle holds nowhere
            dk, _, ok_k = trial(hand_s, obj_s, p.acceleration_m_s2 * direction, p.test_time_s)
            com = dk.xipos[obj]
            dist = float(np.linalg.norm(com - com0)) if ok_k and np.all(np.isfinite(com)) else float("inf")
            travel[k] = dist
            holds[k] = dist < p.max_translation_m
        return SimTestResult(holds=holds, translation_m=travel, settle_translation_m=settle_travel,
                             seconds=time.perf_counter() - t0)
