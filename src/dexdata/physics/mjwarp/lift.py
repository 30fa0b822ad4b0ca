"""The lift rollouts of the ``mjwarp`` backend: a batch of :class:`LiftItem` as N worlds of one
MuJoCo Warp model (:mod:`dexdata.physics.mjwarp.worlds`), stepped together, the observations
reduced on the device (:mod:`dexdata.physics.mjwarp.kernels`).

The hand setup is the mujoco backend's :class:`~dexdata.physics.mujoco.rollout.MujocoRollout`
(URDF, drives, joint-target mapping with mimic joints, per-object compiled models, hand reach);
the observation has the fields and semantics of ``MujocoRollout.run`` but two:

* no early stop of a decided lift (``stop_below_rise_m`` is ignored, ``stopped_early`` is None):
  every world runs to its last frame, which decides the same verdict (the early stop only skips
  frames that cannot change it);
* ``wall_seconds`` is the call's wall time divided by its worlds.

Buffer overflow (MuJoCo Warp's ``Data.overflow`` bits, sticky per world): the contact pool
(``naconmax``) is shared by the worlds of a call, so a full pool sets every world's bit, and a full
constraint buffer (``njmax``) its world's; an affected world is labelled ``unstable`` with the
overflow in its reason (after ``overflow_retries`` reruns with doubled buffers), never a label
computed with dropped contacts.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
import warp as wp

from dexdata.physics.mjwarp import kernels as K
from dexdata.physics.mjwarp.worlds import ObjectModel, distinct_objects, slot_model, static_geom_poses, static_geoms
from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.types import LiftItem, RolloutObservation, base_pose, check_object

# MuJoCo Warp overflow bits that mean contacts or constraints were dropped (types.OverflowType);
# ITERATIONS / LS_ITERATIONS (solver iteration limits) drop nothing, as in the CPU engine
DROPPING_OVERFLOWS = {1 << 0: "nefc > njmax (constraints dropped)", 1 << 1: "njmax_nnz (constraint Jacobian full)",
                      1 << 2: "broadphase pairs > naconmax", 1 << 3: "contacts > naconmax (contacts dropped)",
                      1 << 4: "CCD contacts > naccdmax"}


@dataclass(frozen=True)
class Buffers:
    """MuJoCo Warp's buffer sizes per world: contacts (the pool of a call is ``naconmax_per_world``
    times its worlds) and constraint rows."""

    naconmax_per_world: int
    njmax_per_world: int

    def doubled(self) -> "Buffers":
        return Buffers(2 * self.naconmax_per_world, 2 * self.njmax_per_world)


def overflow_text(bits: int, buffers: Buffers) -> str | None:
    """The reason of a world whose overflow bits dropped something (None if none did)."""
    names = [t for b, t in DROPPING_OVERFLOWS.items() if bits & b]
    if not names:
        return None
    return (f"{OVERFLOW_PREFIX}: {', '.join(names)} (naconmax_per_world {buffers.naconmax_per_world}, "
            f"njmax_per_world {buffers.njmax_per_world}); contacts were dropped, no label")


OVERFLOW_PREFIX = "mjwarp buffer overflow"


def overflow_flagged(result) -> bool:
    """Whether a result (a :class:`RolloutObservation` or a grasp test's
    :class:`~dexdata.physics.types.SimTestResult`) was labelled for a buffer overflow."""
    reason = getattr(result, "unstable", None)
    if reason is None:
        reason = getattr(result, "extra", {}).get("unstable")
    return bool(reason) and str(reason).startswith(OVERFLOW_PREFIX)


def clear_autoreset(m: mujoco.MjModel) -> None:
    """MuJoCo Warp refuses ``mjDSBL_AUTORESET`` (the CPU model sets it so a diverged state stays
    visible); MuJoCo Warp never resets a world by itself, so the flag is cleared for it."""
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


def check_lift_item(sim: MujocoRollout, it: LiftItem, slots: int, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(base pose, (F, J) joint targets) of item ``i``; ValueError naming the item when unusable."""
    try:
        base = base_pose(it.base_pose_world)
        check_object(it.obj)
        targets = sim.check_targets(it.targets)
    except ValueError as e:
        raise ValueError(f"lift item {i}: {e}") from None
    if len(it.obj.parts_obj_m) > slots:
        raise ValueError(f"lift item {i}: object {it.obj.name!r} has {len(it.obj.parts_obj_m)} convex parts, more "
                         f"than the backend's object_slots {slots}")
    if it.key_frame is not None and not 0 <= int(it.key_frame) < len(targets):
        raise ValueError(f"lift item {i}: key_frame {it.key_frame} is outside the {len(targets)} frames")
    return base, sim.joint_targets(targets)


def start_worlds(mjw, sm, n: int, buffers: "Buffers", qpos: np.ndarray, ctrl: np.ndarray):
    """(model, data, start centre of mass per world) of ``n`` worlds of the slot model ``sm`` on the
    current warp device: the call's contact and constraint buffers, every world's ``qpos`` and
    ``ctrl`` set and forwarded (the lift and the grasp-test calls start the same way)."""
    model = sm.put(mjw)
    data = put_worlds(mjw, sm.model, model, sm.fields, n, buffers, qpos, ctrl)
    return model, data, data.xipos.numpy()[:, sm.obj_body].astype(np.float64)


def put_worlds(mjw, m: mujoco.MjModel, model, fields: dict[str, np.ndarray], n: int, buffers: "Buffers",
               qpos: np.ndarray, ctrl: np.ndarray):
    """The data of ``n`` worlds of ``model`` (the MuJoCo Warp model of ``m`` with the batched
    ``fields``): the call's buffers, the geoms welded to the world posed per world
    (:func:`~dexdata.physics.mjwarp.worlds.static_geom_poses`: MuJoCo Warp poses them once, alike
    in every world, so a per-world ``body_pos`` / ``body_quat`` of a welded body would not move
    them), every world's ``qpos`` and ``ctrl`` set and forwarded."""
    data = mjw.put_data(m, mujoco.MjData(m), nworld=n, naconmax=buffers.naconmax_per_world * n,
                        njmax=buffers.njmax_per_world)
    static = static_geoms(m)
    if np.any(m.geom_bodyid[static] != 0):  # geoms of the world body itself are never moved
        static, pos, mat = static_geom_poses(m, fields, n)
        geom_xpos, geom_xmat = data.geom_xpos.numpy(), data.geom_xmat.numpy()
        geom_xpos[:, static], geom_xmat[:, static] = pos, mat
        data.geom_xpos.assign(geom_xpos)
        data.geom_xmat.assign(geom_xmat)
    data.qpos.assign(qpos.astype(np.float32))
    data.ctrl.assign(ctrl.astype(np.float32))
    mjw.forward(model, data)
    return data


class LiftWorlds:
    """The lift rollouts of one hand in MuJoCo Warp (a :class:`MujocoRollout` for the hand setup).

    Args:
        sim: the mujoco backend's rollout core of the hand (same parameters).
        slots: object mesh slots K per world; batch: B, the batched fields' leading dimension.
    """

    def __init__(self, sim: MujocoRollout, slots: int, batch: int, device: str):
        self.sim = sim
        self.slots = slots
        self.batch = batch
        self.device = device

    def check(self, it: LiftItem, i: int) -> tuple[np.ndarray, np.ndarray]:
        """:func:`check_lift_item` with this backend's slots."""
        return check_lift_item(self.sim, it, self.slots, i)

    def run(self, chunk: Sequence[tuple[LiftItem, tuple]], buffers: Buffers) -> list[RolloutObservation]:
        """One call: the (item, :meth:`check` output) pairs as worlds (at most ``batch``), in order."""
        import mujoco_warp as mjw

        t0 = time.perf_counter()
        sim = self.sim
        items = [it for it, _ in chunk]
        checked = [c for _, c in chunk]
        objects, parts, world_object = distinct_objects([it.obj.parts_obj_m for it in items], self._object_model(items))
        sm = slot_model(sim.build_spec, objects, parts, world_object, [b for b, _ in checked],
                        mjm.base_body_name(sim.hand), self.slots, self.batch, f"{sim.urdf} (mjwarp worlds)")
        m = sm.model
        clear_autoreset(m)
        n = len(items)
        act, obj_dof, qpos0, ctrl0, q_all = self._start(m, items, [q for _, q in checked])
        frames = q_all.shape[1]
        role = self._roles(m, sm.obj_body)
        p = sim.params
        with wp.ScopedDevice(self.device):
            model, data, com0 = start_worlds(mjw, sm, n, buffers, qpos0, ctrl0)
            s = WorldState(n, len(sim.hand.links), frames)
            s.upload(items, [len(q) for _, q in checked])
            targets = wp.array(q_all.astype(np.float32), dtype=float)
            act_wp = wp.array(act.astype(np.int32), dtype=int)
            role_wp = wp.array(role.astype(np.int32), dtype=int)
            steps = sim.steps_per_frame * sim.mj.substeps

            def frame() -> None:
                wp.launch(K.set_ctrl, dim=(n, len(act)), inputs=[s.clock, targets, act_wp, data.ctrl])
                for _ in range(steps):
                    mjw.step(model, data)
                    wp.launch(K.check_state, dim=n, inputs=[s.clock, sim.mj.substeps, m.nq, m.nv, data.qpos, data.qvel,
                                                             data.qacc, sm.obj_body, data.xipos, data.xpos, data.xquat,
                                                             s.stop, s.stop_step, s.frames_run, s.steps_run, s.unstable,
                                                             s.unstable_frame, s.final_com, s.final_pos, s.final_quat])
                    wp.launch(K.reduce_contacts, dim=data.naconmax,
                              inputs=[s.clock, data.nacon, data.naconmax, data.contact.geom, data.contact.dist,
                                      data.contact.worldid, role_wp, s.stop, float(p.touch_distance_m),
                                      s.last_touch_step, s.start_depth])
                    wp.launch(K.check_start, dim=n, inputs=[s.clock, s.nlink, float(p.start_penetration_tol_m),
                                                             s.start_depth, sm.obj_body, data.xipos, data.xpos,
                                                             data.xquat, s.stop, s.stop_step, s.frames_run,
                                                             s.steps_run, s.final_com, s.final_pos, s.final_quat])
                    wp.launch(K.tick_step, dim=1, inputs=[s.clock])
                wp.launch(K.end_frame, dim=n, inputs=[s.clock, sim.steps_per_frame, m.nq, m.nv, data.qpos, data.qvel,
                                                       sm.obj_body, obj_dof, data.xipos, data.xpos, data.xquat,
                                                       data.xmat, float(p.max_object_speed_m_s), s.key_frame,
                                                       s.last_frame, s.stop, s.stop_step, s.frames_run, s.steps_run,
                                                       s.unstable, s.unstable_frame, s.speed_seen, s.max_speed_seen,
                                                       s.key_com, s.has_key, s.final_com, s.final_pos, s.final_quat])
                wp.launch(K.tick_frame, dim=1, inputs=[s.clock])

            run_frames(frame, frames, self.device)
            overflow = data.overflow.numpy()
            host = s.download()
        wall = (time.perf_counter() - t0) / n
        return [self._observation(w, com0[w], host, int(overflow[w]), buffers, wall) for w in range(n)]

    def _object_model(self, items: Sequence[LiftItem]):
        def make(w: int) -> ObjectModel:
            c = self.sim.compiled(items[w].obj)  # the mujoco backend's model of this object
            return ObjectModel(c.model, c.obj_body)

        return make

    def _start(self, m: mujoco.MjModel, items: Sequence[LiftItem], joint_targets: Sequence[np.ndarray]):
        """(actuator ids, the object's first dof, initial qpos (N, nq), initial ctrl (N, nu), the
        (N, F, J) joint targets padded to the longest item with its last frame)."""
        names = self.sim.joint_names
        qadr = np.array([m.jnt_qposadr[m.joint(nm).id] for nm in names])
        act = np.array([m.actuator(nm).id for nm in names])
        obj_joint = m.joint(mjm.OBJECT_NAME + "_free").id
        obj_qadr, obj_dof = int(m.jnt_qposadr[obj_joint]), int(m.jnt_dofadr[obj_joint])
        frames = max(len(q) for q in joint_targets)
        q_all = np.stack([np.concatenate([q, np.repeat(q[-1:], frames - len(q), 0)]) for q in joint_targets])
        qpos0 = np.tile(m.qpos0, (len(items), 1))
        ctrl0 = np.zeros((len(items), m.nu))
        for w, (it, q) in enumerate(zip(items, joint_targets)):
            pos, quat = mjm.pose_to_pos_quat(it.obj.pose_world)
            qpos0[w, obj_qadr:obj_qadr + 7] = np.concatenate([pos, quat])
            qpos0[w, qadr] = q[0]
            ctrl0[w, act] = q[0]
        return act, obj_dof, qpos0, ctrl0, q_all

    def _roles(self, m: mujoco.MjModel, obj_body: int) -> np.ndarray:
        """geom -> a hand link index (``hand.links`` order), -1 the object, -2 the table, -3 else."""
        names = list(self.sim.hand.links)
        idx = {nm: i for i, nm in enumerate(names)}
        role = np.full(m.ngeom, -3, np.int64)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b == obj_body:
                role[g] = -1
            else:
                nm = m.body(b).name
                if nm in idx:
                    role[g] = idx[nm]
        role[m.geom(mjm.TABLE_NAME).id] = -2
        return role

    def _observation(self, w: int, com0: np.ndarray, h: dict, overflow_bits: int, buffers: Buffers,
                     wall_s: float) -> RolloutObservation:
        sim, p = self.sim, self.sim.params
        names = list(sim.hand.links)
        stamps = h["last_touch_step"][w]
        depth = h["start_depth"][w]
        touched = sorted(names[a] for a in np.nonzero(stamps >= 0)[0])
        final = sorted(names[a] for a in np.nonzero(stamps == h["stop_step"][w])[0]) if h["stop_step"][w] >= 0 else []
        start_links = sorted(names[a] for a in np.nonzero(depth > p.start_penetration_tol_m)[0])
        unstable = None
        code, f = int(h["unstable"][w]), int(h["unstable_frame"][w])
        if code == K.UNSTABLE_NONFINITE:
            unstable = f"frame {f}: non-finite hand or object state (mjwarp)"
        elif code == K.UNSTABLE_SPEED:
            unstable = (f"frame {f}: object speed {h['speed_seen'][w]:.1f} m/s > "
                        f"{p.max_object_speed_m_s:g} m/s")
        flow = overflow_text(overflow_bits, buffers)
        if flow is not None:
            unstable = flow
        quat = h["final_quat"][w].astype(np.float64)
        steps = int(h["steps_run"][w])
        return RolloutObservation(
            start_com_world_m=com0.copy(), final_com_world_m=h["final_com"][w].astype(np.float64),
            final_object_pos_world_m=h["final_pos"][w].astype(np.float64),
            final_object_quat_wxyz=quat if quat[0] >= 0 else -quat,
            key_frame_com_world_m=h["key_com"][w].astype(np.float64) if h["has_key"][w] else None,
            start_penetration_m=float(max(0.0, float(depth.max(initial=0.0)))),
            start_penetrating_links=start_links, touched_links=touched, final_contact_links=final,
            max_object_speed_m_s=float(h["max_speed_seen"][w]), unstable=unstable,
            frames_run=int(h["frames_run"][w]), steps_run=steps, sim_seconds=steps * sim.sim.timestep_s,
            wall_seconds=wall_s, stopped_early=None,
        )


def run_frames(frame, frames: int, device: str) -> None:
    """``frame()`` ``frames`` times: on a CUDA device the first one eagerly (it loads the kernels),
    the others as one captured graph replayed."""
    done = 0
    if wp.get_device(device).is_cuda and frames > 1:
        frame()
        done = 1
        try:
            with wp.ScopedCapture() as capture:
                frame()
        except Exception as e:  # a capture records and runs nothing: go on with plain launches
            warnings.warn(f"mjwarp: CUDA graph capture failed ({e}); launching every frame")
        else:
            for _ in range(frames - 1):
                wp.capture_launch(capture.graph)
            return
    for _ in range(frames - done):
        frame()


class WorldState:
    """The per-world reduction arrays of a call (on the current warp device)."""

    def __init__(self, n: int, nlink: int, frames: int):
        self.n, self.nlink = n, nlink
        self.clock = wp.zeros(2, dtype=int)
        for name in ("stop", "frames_run", "steps_run", "unstable", "unstable_frame", "has_key"):
            setattr(self, name, wp.zeros(n, dtype=int))
        self.stop_step = wp.full(n, -1, dtype=int)
        self.last_touch_step = wp.full((n, nlink), -1, dtype=int)
        self.start_depth = wp.zeros((n, nlink), dtype=float)
        self.speed_seen = wp.zeros(n, dtype=float)
        self.max_speed_seen = wp.zeros(n, dtype=float)
        for name in ("key_com", "final_com", "final_pos"):
            setattr(self, name, wp.zeros(n, dtype=wp.vec3))
        self.final_quat = wp.zeros(n, dtype=wp.quat)

    def upload(self, items: Sequence[LiftItem], frames: Sequence[int]) -> None:
        key = [-1 if it.key_frame is None else int(it.key_frame) for it in items]
        self.key_frame = wp.array(np.asarray(key, np.int32), dtype=int)
        self.last_frame = wp.array(np.asarray(frames, np.int32) - 1, dtype=int)

    def download(self) -> dict[str, np.ndarray]:
        names = ("stop", "stop_step", "frames_run", "steps_run", "unstable", "unstable_frame", "has_key",
                 "last_touch_step", "start_depth", "speed_seen", "max_speed_seen", "key_com", "final_com",
                 "final_pos", "final_quat")
        return {nm: getattr(self, nm).numpy() for nm in names}
