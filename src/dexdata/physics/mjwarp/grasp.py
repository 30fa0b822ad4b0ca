"""The 6-direction grasp test of the ``mjwarp`` backend: the trials of
:class:`~dexdata.physics.mujoco.trials.MujocoGraspTest` as MuJoCo Warp worlds.

Two calls per chunk of grasps: the settle (``settle_time_s``, one world per grasp, from the grasp
pose), then the six directions (one world per grasp and direction, from the settled joint
positions and object pose with zero velocities, the direction's acceleration as a force on the
object's centre of mass for ``test_time_s``). Every world starts from a fresh state, so a label
depends on its grasp only. The model of a world is the mujoco backend's test model of its object
(fixed-base ``sim.urdf``, self-collision on, the object gravity-free; the spec is the recipe of
``MujocoGraspTest.compiled``), objects in mesh slots (:mod:`dexdata.physics.mjwarp.worlds`).

A settle whose state became non-finite holds nowhere (as on the CPU); a buffer overflow in either
call labels the grasp with every direction failed, ``translation_m`` inf and
``extra["unstable"]`` naming the overflow.
"""

from __future__ import annotations

import time
from typing import Sequence

import mujoco
import numpy as np
import warp as wp

from dexdata.physics.mjwarp.lift import Buffers, clear_autoreset, overflow_text, run_frames, start_worlds
from dexdata.physics.mjwarp.worlds import ObjectModel, distinct_objects, slot_model
from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.trials import MujocoGraspTest
from dexdata.physics.tasks import grasp_test_joints
from dexdata.physics.types import GRAVITY_DIRECTIONS, GraspTestItem, SimTestResult, check_pose


class GraspWorlds:
    """The grasp tests of one hand in MuJoCo Warp (a :class:`MujocoGraspTest` for the hand setup)."""

    def __init__(self, test: MujocoGraspTest, slots: int, batch: int, device: str):
        self.test = test
        self.slots = slots
        self.batch = batch
        self.device = device

    def build_spec(self, parts_obj_m: Sequence[np.ndarray]) -> mujoco.MjSpec:
        """The mujoco backend's test spec for an object of these parts (``MujocoGraspTest.build_spec``)."""
        return self.test.build_spec(parts_obj_m)

    def check(self, it: GraspTestItem, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(grasp joint values, squeezed targets) in the model's joint order; ValueError naming item ``i``."""
        t = self.test
        try:
            check_pose(f"grasp item {i} root", it.root_world)
            check_pose(f"grasp item {i} object", it.object_world)
            full_q, full_t = grasp_test_joints(t.kin, t.spec.name, it.q_actuated, t.params, it.parts_obj_m)
        except ValueError as e:
            raise ValueError(f"grasp item {i}: {e}") from None
        if len(it.parts_obj_m) > self.slots:
            raise ValueError(f"grasp item {i}: the object has {len(it.parts_obj_m)} convex parts, more than the "
                             f"backend's object_slots {self.slots}")
        return t.to_model_order(full_q), t.to_model_order(full_t)

    def run(self, chunk: Sequence[tuple[GraspTestItem, tuple]], buffers: Buffers) -> list[SimTestResult]:
        """One chunk of grasps (at most ``batch // 6``), in order."""
        t0 = time.perf_counter()
        t, p = self.test, self.test.params
        items = [it for it, _ in chunk]
        hand_q = np.stack([q for _, (q, _) in chunk])
        targets = np.stack([tg for _, (_, tg) in chunk])
        obj_qpos = np.stack([np.concatenate(mjm.pose_to_pos_quat(np.asarray(it.object_world, np.float64)))
                             for it in items])
        settle_steps = int(round(p.settle_time_s / t.sim.timestep_s))
        com0, end, ok, flow = self._trials(items, list(range(len(items))), hand_q, obj_qpos, targets, None,
                                           settle_steps, buffers)
        n = len(items)
        settle_travel = np.where(ok, np.linalg.norm(end["com"] - com0, axis=1), np.inf)
        holds = np.zeros((n, 6), bool)
        travel = np.full((n, 6), np.inf)
        good = [i for i in range(n) if ok[i] and flow[i] is None]
        flow_dir: list = [None] * n
        if good:
            worlds = [i for i in good for _ in range(6)]
            acc = np.tile(p.acceleration_m_s2 * GRAVITY_DIRECTIONS, (len(good), 1))
            _, end_k, ok_k, flow_k = self._trials(items, worlds, end["hand_q"][worlds], end["obj_qpos"][worlds],
                                                  targets[worlds], acc, int(round(p.test_time_s / t.sim.timestep_s)),
                                                  buffers)
            for j, i in enumerate(worlds):
                k = j % 6
                com = end_k["com"][j]
                dist = float(np.linalg.norm(com - com0[i])) if ok_k[j] and np.all(np.isfinite(com)) else np.inf
                travel[i, k] = dist
                holds[i, k] = dist < p.max_translation_m
                flow_dir[i] = flow_dir[i] or flow_k[j]
        wall = (time.perf_counter() - t0) / max(n, 1)
        out = []
        for i in range(n):
            reason = flow[i] or flow_dir[i]
            if reason is not None:
                out.append(SimTestResult(holds=np.zeros(6, bool), translation_m=np.full(6, np.inf),
                                         settle_translation_m=float("inf"), seconds=wall, extra={"unstable": reason}))
            else:
                out.append(SimTestResult(holds=holds[i], translation_m=travel[i],
                                         settle_translation_m=float(settle_travel[i]), seconds=wall))
        return out

    def _trials(self, items: Sequence[GraspTestItem], world_item: Sequence[int], hand_q: np.ndarray,
                obj_qpos: np.ndarray, targets: np.ndarray, acc: np.ndarray | None, steps: int, buffers: Buffers):
        """One MuJoCo Warp call: world w runs item ``world_item[w]`` from ``hand_q[w]`` / ``obj_qpos[w]``
        for ``steps`` SimParams steps, ``acc[w]`` on the object (None: none). Returns (start
        centre of mass per world, end state per world, finite per world, overflow reason per world)."""
        import mujoco_warp as mjw

        t = self.test

        def object_model(w: int) -> ObjectModel:
            m_obj, ids = t.compiled(items[world_item[w]].parts_obj_m)  # the mujoco backend's test model
            return ObjectModel(m_obj, ids[1])

        objects, parts, world_object = distinct_objects([items[i].parts_obj_m for i in world_item], object_model)
        sm = slot_model(self.build_spec, objects, parts, world_object,
                        [np.asarray(items[i].root_world, np.float64) for i in world_item],
                        mjm.base_body_name(t.hand), self.slots, self.batch, f"{t.urdf} (mjwarp grasp worlds)")
        m = sm.model
        clear_autoreset(m)
        qadr = np.array([m.jnt_qposadr[m.joint(nm).id] for nm in t.joint_names])
        act = np.array([m.actuator(nm).id for nm in t.joint_names])
        oq = int(m.jnt_qposadr[m.joint(mjm.OBJECT_NAME + "_free").id])
        n = len(world_item)
        qpos = np.tile(m.qpos0, (n, 1))
        qpos[:, qadr] = hand_q
        qpos[:, oq:oq + 7] = obj_qpos
        ctrl = np.zeros((n, m.nu))
        ctrl[:, act] = targets
        with wp.ScopedDevice(self.device):
            model, data, com0 = start_worlds(mjw, sm, n, buffers, qpos, ctrl)
            if acc is not None:
                xfrc = np.zeros((n, m.nbody, 6), np.float32)
                xfrc[:, sm.obj_body, :3] = t.params.object_mass_kg * acc
                data.xfrc_applied.assign(xfrc)

            def frame() -> None:
                for _ in range(t.mj.substeps):
                    mjw.step(model, data)

            run_frames(frame, steps, self.device)
            q_end = data.qpos.numpy().astype(np.float64)
            finite = (np.isfinite(q_end).all(1) & np.isfinite(data.qvel.numpy()).all(1)
                      & np.isfinite(data.qacc.numpy()).all(1))
            end = {"com": data.xipos.numpy()[:, sm.obj_body].astype(np.float64), "hand_q": q_end[:, qadr],
                   "obj_qpos": q_end[:, oq:oq + 7]}
            flow = [overflow_text(int(b), buffers) for b in data.overflow.numpy()]
        return com0, end, finite, flow
