"""One rollout of :class:`~dexdata.physics.mujoco.rollout.MujocoRollout`, one control frame at a
time: :class:`MujocoSteppedRollout`, the MuJoCo C counterpart of the SAPIEN filter's
:class:`~dexdata.physics.sapien.episode.SteppedRollout` (what the benchmark's closed-loop
evaluation steps with ``--backend mujoco``, :mod:`dexdata.policy.batched`).

:meth:`MujocoRollout.run` / :meth:`~MujocoRollout.run_articulated` take the whole ``(F, 6 + A)``
target array up front; a policy gives its next target only after it has seen the state. A
:class:`MujocoSteppedRollout` is the same rollout cut at control frames: the same compiled model
(hand, table, object parts, or the articulated object, cached per geometry), a fresh ``MjData``
with the object at its start pose and the hand at the first frame, the same drive targets (mimic
joints from their sources), ``steps_per_frame x substeps`` MuJoCo steps per frame with the
contacts read after each, the same start-penetration check (the contacts of the first step), the
same watched MuJoCo warnings and the same instability rule after every frame. So stepping it with
a trajectory's frames, then the last frame held ``hold_frames`` times, is the filter's MuJoCo
rollout step for step (without its early stop of a decided lift), and :meth:`observation` is the
:class:`RolloutObservation` / :class:`ArticulationObservation` the filter's verdict reads.

Differences from ``run``: the caller decides when to stop (``failed`` says when nothing can
succeed any more); after a start penetration, a watched warning or an instability the state is
frozen (later :meth:`step` calls step nothing, as ``run`` stops there) and the observation reports
it; no early stop of a decided lift.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.rollout import MujocoRollout, warning_text
from dexdata.physics.types import (
    ROOT_DOF,
    ArticulatedSimObject,
    ArticulationObservation,
    RolloutObservation,
    SimObject,
    base_pose,
    check_articulated_object,
    check_object,
)


def body_pose7(d: mujoco.MjData, body: int) -> np.ndarray:
    """(7,) a body frame's world pose: position [m], unit quaternion (w, x, y, z), w >= 0."""
    q = np.asarray(d.xquat[body], np.float64)
    return np.concatenate([np.asarray(d.xpos[body], np.float64), q if q[0] >= 0 else -q])


def hand_link_bodies(m: mujoco.MjModel, links) -> dict[str, int]:
    """Hand link name (the URDF's) -> its body id: :func:`~dexdata.physics.mujoco.model.add_hand` makes
    one body per URDF link, named after it, its frame the link frame (the parent joint's origin; a
    fixed joint's child is a body of its own, not merged), so a body's ``xpos`` / ``xquat`` is the
    pose of the link frame the hand model's collision meshes are given in."""
    return {n: int(m.body(n).id) for n in links}


def body_matrix(d: mujoco.MjData, body: int) -> np.ndarray:
    """(4, 4) a body frame's world pose."""
    out = np.eye(4)
    out[:3, :3] = np.asarray(d.xmat[body], np.float64).reshape(3, 3)
    out[:3, 3] = d.xpos[body]
    return out


class MujocoSteppedRollout:
    """A rollout on ``simulator`` (a fresh ``MjData``), stepped one control frame at a time.

    Args:
        simulator: the hand's MuJoCo rollout core (compiled models cached on it).
        obj: a rigid :class:`SimObject` or an :class:`ArticulatedSimObject`.
        first_frame: (6 + A,) the initial state's drive targets (a trajectory's frame 0).
        base_pose_world: (4, 4) the floating base's pose (None: the world frame).
        key_frame: the control frame after which the key-frame state is recorded (None: never).
    """

    def __init__(self, simulator: MujocoRollout, obj: SimObject | ArticulatedSimObject, first_frame: np.ndarray,
                 base_pose_world: np.ndarray | None = None, key_frame: int | None = None):
        self.sim = sim = simulator
        self.articulated = isinstance(obj, ArticulatedSimObject)
        self.key_frame = key_frame
        self._t0 = time.perf_counter()
        base = base_pose(base_pose_world)
        q0 = self._joint_targets(first_frame)
        if self.articulated:
            self.meta = meta = check_articulated_object(obj)
            self.label = obj.label
            self.c = c = sim.compiled_articulated(obj, meta)
            m = c.model
            self._posed = [(c.base_body, *mjm.pose_to_pos_quat(base)),
                           (c.root_body, *mjm.pose_to_pos_quat(obj.pose_world))]
            self._pose_model()
            self.d = d = mujoco.MjData(m)
            for adr, value in c.initial:
                d.qpos[adr] = value
            if obj.joint_value is not None:
                d.qpos[c.joint_qadr] = float(obj.joint_value)
        else:
            check_object(obj)
            self.c = c = sim.compiled(obj)
            m = c.model
            self._posed = [(c.base_body, *mjm.pose_to_pos_quat(base))]
            self._pose_model()
            self.d = d = mujoco.MjData(m)
            pos, quat = mjm.pose_to_pos_quat(obj.pose_world)
            d.qpos[c.obj_qadr:c.obj_qadr + 7] = np.concatenate([pos, quat])
        d.qpos[c.qadr] = q0
        d.ctrl[c.act] = q0
        mujoco.mj_forward(m, d)
        if self.articulated:
            self._values = [float(d.qpos[c.joint_qadr])]
            self._key_value: float | None = None
        else:
            self.com0_world_m = d.xipos[c.obj_body].copy()
            self._key_com: np.ndarray | None = None
        self._touched: set[str] = set()
        self._other: set[str] = set()
        self._last: dict[str, float] = {}
        self.start_penetration_m, self.start_links = 0.0, []
        self.unstable: str | None = None
        self._max_speed = 0.0
        self.steps = self.frames = 0
        col = {n: i for i, n in enumerate(sim.joint_names)}
        self._actuated_cols = np.array([col[n] for n in sim.kin.actuated_names], np.int64)
        self._link_bodies = hand_link_bodies(m, sim.hand.links)

    # -- driving --------------------------------------------------------------------------------
    def _pose_model(self) -> None:
        """Write this rollout's welded poses (the hand base, an articulated root) into the compiled
        model, which rollouts of the same object geometry share: before every step, so rollouts
        stepped in turn (:mod:`dexdata.policy.batched`) each see their own."""
        m = self.c.model
        for body, pos, quat in self._posed:
            m.body_pos[body], m.body_quat[body] = pos, quat

    def _joint_targets(self, frame: np.ndarray) -> np.ndarray:
        targets = self.sim.check_targets(np.asarray(frame, np.float64).reshape(1, -1))
        return self.sim.joint_targets(targets)[0]

    def step(self, frame: np.ndarray) -> None:
        """Drive to ``frame`` (6 + A,) for one control frame (``steps_per_frame`` physics steps of
        ``substeps`` MuJoCo steps each); a failed rollout's state stays frozen."""
        if self.failed:
            return
        sim, c, d = self.sim, self.c, self.d
        m = c.model
        touch = sim.params.touch_distance_m
        substeps = sim.mj.substeps
        self._pose_model()
        d.ctrl[c.act] = self._joint_targets(frame)
        f = self.frames
        for sub in range(sim.steps_per_frame * substeps):
            mujoco.mj_step(m, d)
            if sub % substeps == 0:
                self.steps += 1  # SimParams time steps begun
            warn = warning_text(d)
            if warn is not None:
                self.unstable = f"frame {f}: {warn}"
                break
            first = self.steps == 1 and sub == 0  # contacts of the initial state
            if self.articulated:
                moving, other, table = sim._art_separations(c, d, first)
                self._last = moving
                self._touched.update(n for n, s in moving.items() if s <= touch)
                self._other.update(n for n, s in other.items() if s <= touch)
                seps = (moving, other, table)
            else:
                self._last, table = sim._separations(c, d, first)
                self._touched.update(n for n, s in self._last.items() if s <= touch)
                seps = (self._last, table)
            if first:
                self.start_penetration_m, self.start_links = sim._deepest_overlap(seps)
                if self.start_links:
                    break
        self.frames = f + 1
        if self.failed:
            return
        if self.articulated:
            self._values.append(float(d.qpos[c.joint_qadr]))
            unstable, speed = sim._articulation_instability(c, d)
        else:
            unstable, speed = sim._instability(c, d)
        if math.isfinite(speed):
            self._max_speed = max(self._max_speed, speed)
        if unstable is not None:
            self.unstable = f"frame {f}: {unstable}"
            return
        if f == self.key_frame:
            if self.articulated:
                self._key_value = self._values[-1]
            else:
                self._key_com = d.xipos[c.obj_body].copy()

    # -- state ----------------------------------------------------------------------------------
    @property
    def failed(self) -> bool:
        """A start penetration or an instability: no later step can make the rollout succeed."""
        return bool(self.start_links) or self.unstable is not None

    def hand_qpos(self) -> np.ndarray:
        """(6 + A,) the hand's joint values in a trajectory frame's layout: root x, y, z [m] and
        a, b, c [rad] about the base frame, then the actuated joints (mimic joints left out)."""
        q = np.asarray(self.d.qpos[self.c.qadr], np.float64)
        return np.concatenate([q[:ROOT_DOF], q[self._actuated_cols]])

    def object_pose_world(self) -> np.ndarray:
        """(7,) the object frame's pose: position [m], quaternion (w, x, y, z); an articulated
        object's root link (fixed on the table)."""
        return body_pose7(self.d, self.c.root_body if self.articulated else self.c.obj_body)

    def part_poses_world(self) -> dict[str, np.ndarray]:
        """Part name -> (4, 4) pose in the world: ``"object"`` for a rigid object, every link (by
        its URDF name) of an articulated one."""
        if self.articulated:
            return {name: body_matrix(self.d, b) for b, name in self.c.object_body_names.items()}
        return {"object": body_matrix(self.d, self.c.obj_body)}

    def hand_link_poses_world(self) -> dict[str, np.ndarray]:
        """Hand link name (the URDF's) -> (4, 4) pose of the link frame in the world: every link of
        the simulation URDF (the floating base's frames too), SAPIEN's
        :meth:`~dexdata.physics.sapien.episode.SteppedRollout.hand_link_poses_world` (the camera's
        occluder poses)."""
        return {n: body_matrix(self.d, b) for n, b in self._link_bodies.items()}

    def joint_value(self) -> float:
        """The interactable joint's value [rad or m] (articulated objects)."""
        return float(self._values[-1])

    def lift_height_m(self) -> float:
        """The rise of the rigid object's centre of mass since the start [m]."""
        return float(self.d.xipos[self.c.obj_body][2] - self.com0_world_m[2])

    def observation(self) -> RolloutObservation | ArticulationObservation:
        """What the rollout did so far, as the filter's verdict reads it (the last MuJoCo step's
        contacts are the final contacts)."""
        sim, d, c = self.sim, self.d, self.c
        touch = sim.params.touch_distance_m
        final = sorted(n for n, s in self._last.items() if s <= touch)
        common = dict(start_penetration_m=self.start_penetration_m, start_penetrating_links=list(self.start_links),
                      touched_links=sorted(self._touched), final_contact_links=final, unstable=self.unstable,
                      frames_run=self.frames, steps_run=self.steps, sim_seconds=self.steps * sim.sim.timestep_s,
                      wall_seconds=time.perf_counter() - self._t0)
        if self.articulated:
            inter = self.meta["interactable"]
            return ArticulationObservation(
                object_name=self.label, moving_link=str(inter["link"]), joint_name=str(inter["joint"]),
                joint_type=str(inter["type"]), opening_sign=int(inter["opening_sign"]), closed=float(inter["closed"]),
                open_target=float(inter["open_target"]), lower=float(inter["lower"]), upper=float(inter["upper"]),
                joint_values=np.asarray(self._values, np.float64), key_frame_joint_value=self._key_value,
                touched_other_links=sorted(self._other), max_link_speed_m_s=float(self._max_speed), **common)
        quat = d.xquat[c.obj_body].astype(np.float64).copy()
        return RolloutObservation(
            start_com_world_m=self.com0_world_m, final_com_world_m=d.xipos[c.obj_body].copy(),
            final_object_pos_world_m=d.xpos[c.obj_body].copy(),
            final_object_quat_wxyz=quat if quat[0] >= 0 else -quat, key_frame_com_world_m=self._key_com,
            max_object_speed_m_s=float(self._max_speed), **common)


class MujocoEpisodeBatch:
    """N closed-loop episodes on the MuJoCo C engine, stepped together one control frame at a time
    (each a :class:`MujocoSteppedRollout`, stepped in turn on the CPU): the batched interface of
    :mod:`dexdata.policy.batched`, the same as :class:`dexdata.physics.mjwarp.episode.MjwarpEpisodeBatch`.

    An episode is done after ``horizon_steps[i]`` control frames or when it failed (a start
    penetration or an instability: it cannot succeed any more); a done episode is not stepped.

    Args:
        sim: the hand's MuJoCo rollout core.
        objects: per episode, a rigid :class:`SimObject` or an :class:`ArticulatedSimObject`.
        first_frames: (N, 6 + A) the initial drive targets; ``base_poses_world``: N (4, 4).
        key_frames: per episode, the key frame (or None); ``horizon_steps``: per episode, its frames.
    """

    def __init__(self, sim: MujocoRollout, objects, first_frames, base_poses_world, key_frames, horizon_steps):
        n = len(objects)
        if not (len(first_frames) == len(base_poses_world) == len(key_frames) == len(horizon_steps) == n) or n < 1:
            raise ValueError(f"MujocoEpisodeBatch: {n} objects, {len(first_frames)} first frames, "
                             f"{len(base_poses_world)} base poses, {len(key_frames)} key frames and "
                             f"{len(horizon_steps)} horizons (one each per episode, at least one)")
        self.sim = sim
        self.horizon_steps = np.asarray(horizon_steps, np.int64)
        self.rollouts = [MujocoSteppedRollout(sim, o, f, b, k)
                         for o, f, b, k in zip(objects, first_frames, base_poses_world, key_frames)]

    @property
    def num_episodes(self) -> int:
        return len(self.rollouts)

    @property
    def finger_of(self) -> dict[str, str]:
        return self.sim.finger_of

    def frames(self) -> np.ndarray:
        """(N,) control frames each episode has run."""
        return np.array([r.frames for r in self.rollouts], np.int64)

    def done(self) -> np.ndarray:
        """(N,) bool: the episode reached its horizon or failed."""
        return np.array([r.failed or r.frames >= h for r, h in zip(self.rollouts, self.horizon_steps)])

    def step(self, actions: np.ndarray) -> None:
        """Drive every episode that is not done to its row of ``actions`` (N, 6 + A) for one frame."""
        actions = np.asarray(actions, np.float64)
        for r, a, d in zip(self.rollouts, actions, self.done()):
            if not d:
                r.step(a)

    def hand_qpos(self) -> np.ndarray:
        """(N, 6 + A) the hands' joint values in the action layout."""
        return np.stack([r.hand_qpos() for r in self.rollouts])

    def part_poses_world(self) -> list[dict[str, np.ndarray]]:
        """Per episode, part name -> (4, 4) world pose (the camera's input)."""
        return [r.part_poses_world() for r in self.rollouts]

    def hand_link_poses_world(self) -> list[dict[str, np.ndarray]]:
        """Per episode, hand link name -> (4, 4) world pose of the link frame (the camera's occluders)."""
        return [r.hand_link_poses_world() for r in self.rollouts]

    def object_heights_m(self) -> np.ndarray:
        """(N,) the objects' frame heights z [m] (an articulated object's root link)."""
        return np.array([r.object_pose_world()[2] for r in self.rollouts])

    def observations(self) -> list[RolloutObservation | ArticulationObservation]:
        """Per episode, what its rollout did so far, as the filter's verdict reads it."""
        return [r.observation() for r in self.rollouts]
