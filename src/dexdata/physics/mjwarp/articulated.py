"""The articulation rollouts of the ``mjwarp`` backend: a batch of :class:`ArticulationItem` as
MuJoCo Warp worlds, one MuJoCo Warp model per articulated object version.

Articulated objects have different kinematic trees (bodies, joints, dofs), which batched model
fields cannot express, so the worlds of a call share one object version: the mujoco backend's own
compiled model of the hand, the table and that object
(:meth:`~dexdata.physics.mujoco.rollout.MujocoRollout.compiled_articulated`, built by
:func:`~dexdata.physics.mujoco.articulated.add_articulated`; copied, MuJoCo Warp's flags set on
the copy), its worlds the items of that object. Per world only two bodies' ``body_pos`` /
``body_quat`` differ (batched fields): the hand's base (the item's base pose) and the object's
root (welded to the world at the item's object pose). MuJoCo Warp poses the geoms of bodies welded
to the world once, when the data is made, and never again, so the root's geoms are posed per world
on the host (:func:`~dexdata.physics.mjwarp.lift.put_worlds`) and written into the data. Every other value is the CPU
model's, so world w is the model ``MujocoRollout.run_articulated`` steps for its item.

The observation has the fields and semantics of ``MujocoRollout.run_articulated``, reduced on the
device after every MuJoCo step (:mod:`dexdata.physics.mjwarp.kernels`' ``check_state``,
``check_start``, ``tick_step`` and :func:`reduce_art_contacts` here) and every control frame
(:func:`end_art_frame`: the interactable joint's value, the fastest object link's centre-of-mass
speed, the key frame, the last frame); ``wall_seconds`` is the call's wall time divided by its
worlds. A non-finite state is ``"frame f: non-finite hand or object state (mjwarp)"``, a buffer
overflow (:func:`~dexdata.physics.mjwarp.lift.overflow_text`) labels the world ``unstable``.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
import warp as wp

from dexdata.physics.mjwarp import kernels as K
from dexdata.physics.mjwarp.lift import Buffers, WorldState, clear_autoreset, overflow_text, put_worlds, run_frames
from dexdata.physics.mjwarp.worlds import POSED_FIELDS
from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.types import ArticulationItem, ArticulationObservation, base_pose, check_articulated_object

ROLE_MOVING, ROLE_TABLE, ROLE_OTHER = -1, -2, -4  # geom roles of ``_CompiledArticulated.role``


@wp.kernel
def reduce_art_contacts(clock: wp.array(dtype=int), nacon: wp.array(dtype=int), naconmax: int,
                        contact_geom: wp.array(dtype=wp.vec2i), contact_dist: wp.array(dtype=float),
                        contact_world: wp.array(dtype=int), geom_role: wp.array(dtype=int),
                        stop: wp.array(dtype=int), touch_m: float, last_touch_step: wp.array2d(dtype=int),
                        other_touched: wp.array2d(dtype=int), start_depth_m: wp.array2d(dtype=float)):
    """Per contact of a hand link (role >= 0): with the moving link within ``touch_m`` it stamps
    ``last_touch_step``, with another object link ``other_touched``; at the first step the deepest
    overlap per link with any object link or the table (``MujocoRollout._art_separations``)."""
    i = wp.tid()
    if i >= wp.min(nacon[0], naconmax):
        return
    w = contact_world[i]
    if stop[w] != K.STOP_NONE:
        return
    g = contact_geom[i]
    if g[0] < 0 or g[1] < 0:
        return
    a = geom_role[g[0]]
    b = geom_role[g[1]]
    if a < 0:
        t = a
        a = b
        b = t
    if a < 0 or b >= 0:
        return
    d = contact_dist[i]
    step = clock[1]
    if d <= touch_m:
        if b == ROLE_MOVING:
            last_touch_step[w, a] = step
        elif b == ROLE_OTHER:
            other_touched[w, a] = 1
    if step == 0 and (b == ROLE_MOVING or b == ROLE_OTHER or b == ROLE_TABLE):
        wp.atomic_max(start_depth_m, w, a, -d)


@wp.kernel
def end_art_frame(clock: wp.array(dtype=int), steps_per_frame: int, nq: int, nv: int, qpos: wp.array2d(dtype=float),
                  qvel: wp.array2d(dtype=float), joint_qadr: int, bodies: wp.array(dtype=int),
                  body_root: wp.array(dtype=int), cvel: wp.array2d(dtype=wp.spatial_vector),
                  xipos: wp.array2d(dtype=wp.vec3), subtree_com: wp.array2d(dtype=wp.vec3), max_speed_m_s: float,
                  key_frame: wp.array(dtype=int), last_frame: wp.array(dtype=int), stop: wp.array(dtype=int),
                  stop_step: wp.array(dtype=int), frames_run: wp.array(dtype=int), steps_run: wp.array(dtype=int),
                  unstable: wp.array(dtype=int), unstable_frame: wp.array(dtype=int),
                  speed_seen: wp.array(dtype=float), speed_body: wp.array(dtype=int),
                  max_speed_seen: wp.array(dtype=float), values: wp.array2d(dtype=float),
                  nvalues: wp.array(dtype=int), key_value: wp.array(dtype=float), has_key: wp.array(dtype=int)):
    """The control frame's record and checks (``MujocoRollout.run_articulated`` after its steps and
    ``_articulation_instability``): the joint value, the fastest object link's centre-of-mass
    speed (``mj_objectVelocity``'s: ``cvel`` moved from the root's subtree centre to ``xipos``)."""
    w = wp.tid()
    if stop[w] != K.STOP_NONE:
        return
    f = clock[0]
    frames_run[w] = f + 1
    values[w, f + 1] = qpos[w, joint_qadr]
    nvalues[w] = f + 2
    finite = int(1)
    for k in range(nq):
        if not wp.isfinite(qpos[w, k]):
            finite = 0
    for k in range(nv):
        if not wp.isfinite(qvel[w, k]):
            finite = 0
    best = int(-1)
    top = float(0.0)
    if finite == 1:
        for k in range(bodies.shape[0]):
            b = bodies[k]
            c = cvel[w, b]
            arm = xipos[w, b] - subtree_com[w, body_root[k]]
            v = wp.vec3(c[3], c[4], c[5]) + wp.cross(wp.vec3(c[0], c[1], c[2]), arm)
            s = wp.length(v)
            if not wp.isfinite(s):
                finite = 0
            elif best < 0 or s > top:
                best = k
                top = s
    if finite == 1:
        max_speed_seen[w] = wp.max(max_speed_seen[w], top)
    done = int(0)
    if finite == 0:
        unstable[w] = K.UNSTABLE_NONFINITE
        done = K.STOP_UNSTABLE
    elif top > max_speed_m_s:
        unstable[w] = K.UNSTABLE_SPEED
        speed_seen[w] = top
        speed_body[w] = best
        done = K.STOP_UNSTABLE
    else:
        if f == key_frame[w]:
            key_value[w] = values[w, f + 1]
            has_key[w] = 1
        if f == last_frame[w]:
            done = K.STOP_END
    if done != 0:
        stop[w] = done
        stop_step[w] = clock[1] - 1
        steps_run[w] = (f + 1) * steps_per_frame
        if done == K.STOP_UNSTABLE:
            unstable_frame[w] = f


@dataclass(frozen=True)
class CheckedArticulation:
    """One item, checked: its base pose, (F, J) joint targets (model joint order), the object's
    ``articulation.json`` and its model key (:meth:`MujocoRollout.articulated_key`)."""

    base_world: np.ndarray
    joint_targets: np.ndarray
    meta: dict
    model_key: tuple


def model_groups(checked: Sequence[CheckedArticulation]) -> list[list[int]]:
    """The item indices per model (object version), groups in order of first appearance, items in
    input order inside a group."""
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(checked):
        groups.setdefault(c.model_key, []).append(i)
    return list(groups.values())


def posed_fields(m: mujoco.MjModel, base_body: int, root_body: int, base_poses: Sequence[np.ndarray],
                 root_poses: Sequence[np.ndarray], batch: int) -> dict[str, np.ndarray]:
    """:data:`POSED_FIELDS` with a leading world dimension ``batch`` (>= the worlds): the model's
    values, the hand base and the object root at each world's (4, 4) pose; worlds past the given
    ones repeat the last (never stepped)."""
    n = len(base_poses)
    if not 0 < n <= batch or len(root_poses) != n:
        raise ValueError(f"{n} worlds ({len(root_poses)} object poses) for a batch of {batch}")
    fields = {f: np.broadcast_to(np.asarray(getattr(m, f)), (batch, *getattr(m, f).shape)).copy() for f in POSED_FIELDS}
    for body, poses in ((base_body, base_poses), (root_body, root_poses)):
        pq = [mjm.pose_to_pos_quat(np.asarray(p, np.float64)) for p in poses]
        pq += [pq[-1]] * (batch - n)
        fields["body_pos"][:, body] = np.stack([p for p, _ in pq])
        fields["body_quat"][:, body] = np.stack([q for _, q in pq])
    return fields


class ArticulationWorlds:
    """The articulation rollouts of one hand in MuJoCo Warp (a :class:`MujocoRollout` for the hand
    setup and the per-object compiled models).

    Args:
        sim: the mujoco backend's rollout core of the hand (same parameters).
        batch: B, the leading dimension of the batched pose fields (>= the worlds of a call).
    """

    def __init__(self, sim: MujocoRollout, batch: int, device: str):
        self.sim = sim
        self.batch = batch
        self.device = device

    def check(self, it: ArticulationItem, i: int) -> CheckedArticulation:
        """Item ``i`` checked and its object's model compiled (so a bad object URDF fails before any
        world runs); ValueError / FileNotFoundError naming the item when unusable."""
        try:
            base = base_pose(it.base_pose_world)
            meta = check_articulated_object(it.obj)
            targets = self.sim.check_targets(it.targets)
        except ValueError as e:
            raise ValueError(f"articulation item {i}: {e}") from None
        except FileNotFoundError as e:
            raise FileNotFoundError(f"articulation item {i}: {e}") from None
        if it.key_frame is not None and not 0 <= int(it.key_frame) < len(targets):
            raise ValueError(f"articulation item {i}: key_frame {it.key_frame} is outside the {len(targets)} frames")
        self.sim.compiled_articulated(it.obj, meta)
        return CheckedArticulation(base, self.sim.joint_targets(targets), meta,
                                   self.sim.articulated_key(it.obj, meta))

    def run(self, chunk: Sequence[tuple[ArticulationItem, CheckedArticulation]],
            buffers: Buffers) -> list[ArticulationObservation]:
        """One call: the (item, :meth:`check` output) pairs of one object version as worlds (at
        most ``batch``), in order."""
        import mujoco_warp as mjw

        t0 = time.perf_counter()
        sim = self.sim
        items = [it for it, _ in chunk]
        checked = [c for _, c in chunk]
        if len({c.model_key for c in checked}) != 1:
            raise ValueError("ArticulationWorlds.run: the items of a call must share one object version "
                             "(group them with model_groups)")
        n = len(items)
        c = sim.compiled_articulated(items[0].obj, checked[0].meta)
        m = copy.deepcopy(c.model)  # the CPU model stays as the mujoco backend uses it
        clear_autoreset(m)
        fields = posed_fields(m, c.base_body, c.root_body, [k.base_world for k in checked],
                              [it.obj.pose_world for it in items], self.batch)
        qpos0, ctrl0, q_all = self._start(m, c, items, [k.joint_targets for k in checked])
        frames = q_all.shape[1]
        nlink = len(sim.hand.links)
        p = sim.params
        bodies = np.asarray(c.object_bodies, np.int32)
        with wp.ScopedDevice(self.device):
            model = mjw.put_model(m, batch_sizes={f: self.batch for f in fields})
            for name, value in fields.items():
                getattr(model, name).assign(value)
            data = put_worlds(mjw, m, model, fields, n, buffers, qpos0, ctrl0)  # the root's geoms posed per world
            s = WorldState(n, nlink, frames)
            s.upload([_KeyOnly(it.key_frame) for it in items], [len(k.joint_targets) for k in checked])
            start_values = np.zeros((n, frames + 1), np.float32)
            start_values[:, 0] = qpos0[:, c.joint_qadr]
            values = wp.array(start_values, dtype=float)
            nvalues = wp.array(np.ones(n, np.int32), dtype=int)
            other_touched = wp.zeros((n, nlink), dtype=int)
            speed_body = wp.full(n, -1, dtype=int)
            key_value = wp.zeros(n, dtype=float)
            targets = wp.array(q_all.astype(np.float32), dtype=float)
            act_wp = wp.array(c.act.astype(np.int32), dtype=int)
            role_wp = wp.array(c.role.astype(np.int32), dtype=int)
            bodies_wp = wp.array(bodies, dtype=int)
            roots_wp = wp.array(m.body_rootid[bodies].astype(np.int32), dtype=int)
            steps = sim.steps_per_frame * sim.mj.substeps
            obj_body = c.root_body  # the kernels' final-pose record (unused here) reads the root

            def frame() -> None:
                wp.launch(K.set_ctrl, dim=(n, len(c.act)), inputs=[s.clock, targets, act_wp, data.ctrl])
                for _ in range(steps):
                    mjw.step(model, data)
                    wp.launch(K.check_state, dim=n, inputs=[s.clock, sim.mj.substeps, m.nq, m.nv, data.qpos, data.qvel,
                                                             data.qacc, obj_body, data.xipos, data.xpos, data.xquat,
                                                             s.stop, s.stop_step, s.frames_run, s.steps_run, s.unstable,
                                                             s.unstable_frame, s.final_com, s.final_pos, s.final_quat])
                    wp.launch(reduce_art_contacts, dim=data.naconmax,
                              inputs=[s.clock, data.nacon, data.naconmax, data.contact.geom, data.contact.dist,
                                      data.contact.worldid, role_wp, s.stop, float(p.touch_distance_m),
                                      s.last_touch_step, other_touched, s.start_depth])
                    wp.launch(K.check_start, dim=n, inputs=[s.clock, nlink, float(p.start_penetration_tol_m),
                                                             s.start_depth, obj_body, data.xipos, data.xpos,
                                                             data.xquat, s.stop, s.stop_step, s.frames_run,
                                                             s.steps_run, s.final_com, s.final_pos, s.final_quat])
                    wp.launch(K.tick_step, dim=1, inputs=[s.clock])
                wp.launch(end_art_frame, dim=n,
                          inputs=[s.clock, sim.steps_per_frame, m.nq, m.nv, data.qpos, data.qvel, c.joint_qadr,
                                  bodies_wp, roots_wp, data.cvel, data.xipos, data.subtree_com,
                                  float(p.max_object_speed_m_s), s.key_frame, s.last_frame, s.stop, s.stop_step,
                                  s.frames_run, s.steps_run, s.unstable, s.unstable_frame, s.speed_seen, speed_body,
                                  s.max_speed_seen, values, nvalues, key_value, s.has_key])
                wp.launch(K.tick_frame, dim=1, inputs=[s.clock])

            run_frames(frame, frames, self.device)
            overflow = data.overflow.numpy()
            host = s.download()
            host.update(values=values.numpy(), nvalues=nvalues.numpy(), other_touched=other_touched.numpy(),
                        speed_body=speed_body.numpy(), key_value=key_value.numpy())
        wall = (time.perf_counter() - t0) / n
        return [self._observation(w, c, items[w], checked[w].meta, host, int(overflow[w]), buffers, wall)
                for w in range(n)]

    @staticmethod
    def _start(m: mujoco.MjModel, c, items: Sequence[ArticulationItem], joint_targets: Sequence[np.ndarray]):
        """(initial qpos (N, nq), initial ctrl (N, nu), the (N, F, J) joint targets padded to the
        longest item with its last frame): ``run_articulated``'s start state per world."""
        frames = max(len(q) for q in joint_targets)
        q_all = np.stack([np.concatenate([q, np.repeat(q[-1:], frames - len(q), 0)]) for q in joint_targets])
        qpos0 = np.tile(m.qpos0, (len(items), 1))
        ctrl0 = np.zeros((len(items), m.nu))
        for w, (it, q) in enumerate(zip(items, joint_targets)):
            for adr, value in c.initial:
                qpos0[w, adr] = value
            if it.obj.joint_value is not None:
                qpos0[w, c.joint_qadr] = float(it.obj.joint_value)
            qpos0[w, c.qadr] = q[0]
            ctrl0[w, c.act] = q[0]
        return qpos0, ctrl0, q_all

    def _observation(self, w: int, c, it: ArticulationItem, meta: dict, h: dict, overflow_bits: int,
                     buffers: Buffers, wall_s: float) -> ArticulationObservation:
        sim, p = self.sim, self.sim.params
        names = list(sim.hand.links)
        inter = meta["interactable"]
        stamps = h["last_touch_step"][w]
        depth = h["start_depth"][w]
        stop_step = int(h["stop_step"][w])
        final = sorted(names[a] for a in np.nonzero(stamps == stop_step)[0]) if stop_step >= 0 else []
        unstable = None
        code, f = int(h["unstable"][w]), int(h["unstable_frame"][w])
        if code == K.UNSTABLE_NONFINITE:
            unstable = f"frame {f}: non-finite hand or object state (mjwarp)"
        elif code == K.UNSTABLE_SPEED:
            link = c.object_body_names[int(c.object_bodies[int(h["speed_body"][w])])]
            unstable = (f"frame {f}: object link {link!r} speed {h['speed_seen'][w]:.1f} m/s > "
                        f"{p.max_object_speed_m_s:g} m/s")
        flow = overflow_text(overflow_bits, buffers)
        if flow is not None:
            unstable = flow
        steps = int(h["steps_run"][w])
        return ArticulationObservation(
            object_name=it.obj.label, moving_link=str(inter["link"]), joint_name=str(inter["joint"]),
            joint_type=str(inter["type"]), opening_sign=int(inter["opening_sign"]), closed=float(inter["closed"]),
            open_target=float(inter["open_target"]), lower=float(inter["lower"]), upper=float(inter["upper"]),
            joint_values=h["values"][w, :int(h["nvalues"][w])].astype(np.float64),
            key_frame_joint_value=float(h["key_value"][w]) if h["has_key"][w] else None,
            start_penetration_m=float(max(0.0, float(depth.max(initial=0.0)))),
            start_penetrating_links=sorted(names[a] for a in np.nonzero(depth > p.start_penetration_tol_m)[0]),
            touched_links=sorted(names[a] for a in np.nonzero(stamps >= 0)[0]), final_contact_links=final,
            touched_other_links=sorted(names[a] for a in np.nonzero(h["other_touched"][w])[0]),
            max_link_speed_m_s=float(h["max_speed_seen"][w]), unstable=unstable, frames_run=int(h["frames_run"][w]),
            steps_run=steps, sim_seconds=steps * sim.sim.timestep_s, wall_seconds=wall_s,
        )


@dataclass(frozen=True)
class _KeyOnly:
    """What :meth:`WorldState.upload` reads of an item (its key frame)."""

    key_frame: int | None
