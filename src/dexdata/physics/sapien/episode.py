"""One rollout of :class:`~dexdata.physics.sapien.rollout.TrajectorySimulator`, one control frame at
a time: :class:`SteppedRollout` (what the benchmark environments of :mod:`dexdata.envs` step).

:meth:`TrajectorySimulator.run` / :meth:`~TrajectorySimulator.run_articulated` take the whole
``(F, 6 + A)`` target array up front; a policy gives its next target only after it has seen the
state. A :class:`SteppedRollout` is the same rollout cut at control frames: the same fresh scene
(the simulator's ``_reset`` / ``_reset_articulated``: table, hand at the first frame, object), the
same drive targets (mimic joints from their sources), the same ``steps_per_frame`` physics steps
per frame and the same contact bookkeeping (touches, start penetration, instability). So stepping it
with a trajectory's frames, then the last frame held ``hold_frames`` times, makes the filter's
physics step for step, and :meth:`observation` is the :class:`RolloutObservation` /
:class:`ArticulationObservation` that the filter's verdict (:mod:`dexdata.physics.tasks`) reads.

Differences from ``run``, none of which changes the physics: the rollout does not stop at a start
penetration, an instability or a decided lift (the caller decides when to stop; the first
instability is kept and the observation reports it), and the first frame is given at construction
(the initial state) and again as the first :meth:`step`, as ``run`` drives row 0 first.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dexdata.physics.sapien.rollout import OBJECT_ENTITY, OBJECT_LINK_PREFIX, TrajectorySimulator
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


def _pose7(pose) -> np.ndarray:
    """(7,) position [m] and unit quaternion (w, x, y, z), w >= 0, of a ``sapien.Pose``."""
    q = np.asarray(pose.q, np.float64)
    return np.concatenate([np.asarray(pose.p, np.float64), q if q[0] >= 0 else -q])


class SteppedRollout:
    """A rollout on ``simulator`` in a fresh scene, stepped one control frame at a time.

    Args:
        simulator: the hand's simulator (its scene is rebuilt for this rollout).
        obj: a rigid :class:`SimObject` or an :class:`ArticulatedSimObject`.
        first_frame: (6 + A,) the initial state's drive targets (a trajectory's frame 0).
        base_pose_world: (4, 4) the floating base's pose (None: the world frame).
        key_frame: the control frame after which the key-frame state is recorded (None: never).
    """

    def __init__(self, simulator: TrajectorySimulator, obj: SimObject | ArticulatedSimObject,
                 first_frame: np.ndarray, base_pose_world: np.ndarray | None = None,
                 key_frame: int | None = None):
        self.sim = sim = simulator
        self.articulated = isinstance(obj, ArticulatedSimObject)
        self.key_frame = key_frame
        self._t0 = time.perf_counter()
        sim._base_pose = base_pose(base_pose_world)
        q0 = self._joint_targets(first_frame)
        if self.articulated:
            self.meta = check_articulated_object(obj)
            self.label = obj.label
            sim._reset_articulated(q0, obj, self.meta)
            self._values = [sim._joint_value()]
            self._key_value: float | None = None
        else:
            check_object(obj)
            sim._reset(q0, obj)
            self.com0_world_m = sim._com_world()
            self._key_com: np.ndarray | None = None
        self._touched: set[str] = set()
        self._other: set[str] = set()
        self.start_penetration_m, self.start_links = 0.0, []
        self.unstable: str | None = None
        self._max_speed = 0.0
        self.steps = self.frames = 0
        act = {n: i for i, n in enumerate(j.name for j in sim.joints)}
        self._actuated_cols = np.array([act[n] for n in sim.kin.actuated_names], np.int64)

    # -- driving --------------------------------------------------------------------------------
    def _joint_targets(self, frame: np.ndarray) -> np.ndarray:
        targets = self.sim._check_targets(np.asarray(frame, np.float64).reshape(1, -1))
        return self.sim.joint_targets(targets)[0]

    @property
    def scene(self):
        """The rollout's ``sapien.Scene``."""
        return self.sim.scene

    def step(self, frame: np.ndarray) -> None:
        """Drive to ``frame`` (6 + A,) for one control frame (``steps_per_frame`` physics steps)."""
        sim, touch = self.sim, self.sim.params.touch_distance_m
        row = self._joint_targets(frame).tolist()
        sim._drive_to(row)
        step = sim.scene.physx_system.step
        for _ in range(sim.steps_per_frame):
            step()
            self.steps += 1
            first = self.steps == 1  # contacts of the initial state: the penetration check too
            if self.articulated:
                moving = sim._moving_entity
                seps = sim._hand_separations() if first else sim._hand_separations(
                    False, {moving: self._touched}, self._other)
                for body, sep in seps.items():
                    if body == moving:
                        self._touched.update(n for n, s in sep.items() if s <= touch)
                    elif body.startswith(OBJECT_LINK_PREFIX):
                        self._other.update(n for n, s in sep.items() if s <= touch)
                if first:
                    self.start_penetration_m, self.start_links = sim._deepest_overlap(list(seps.values()))
            elif first:
                obj_sep, table_sep = sim._hand_contacts()
                self._touched.update(n for n, s in obj_sep.items() if s <= touch)
                self.start_penetration_m, self.start_links = sim._start_penetration(obj_sep, table_sep)
            else:
                seps = sim._hand_separations(False, {OBJECT_ENTITY: self._touched}).get(OBJECT_ENTITY)
                if seps:
                    self._touched.update(n for n, s in seps.items() if s <= touch)
        f = self.frames
        self.frames += 1
        if self.articulated:
            self._values.append(sim._joint_value())
            unstable, speed = sim._articulation_instability()
            if f == self.key_frame:
                self._key_value = self._values[-1]
        else:
            unstable, speed = sim._instability()
            if f == self.key_frame:
                self._key_com = sim._com_world()
        if math.isfinite(speed):
            self._max_speed = max(self._max_speed, speed)
        if unstable is not None and self.unstable is None:
            self.unstable = f"frame {f}: {unstable}"

    # -- state ----------------------------------------------------------------------------------
    @property
    def failed(self) -> bool:
        """A start penetration or an instability: no later step can make the rollout succeed."""
        return bool(self.start_links) or self.unstable is not None

    def hand_qpos(self) -> np.ndarray:
        """(6 + A,) the hand's joint values in a trajectory frame's layout: root x, y, z [m] and
        a, b, c [rad] about the base frame, then the actuated joints (mimic joints left out)."""
        q = np.asarray(self.sim.robot.get_qpos(), np.float64)
        return np.concatenate([q[:ROOT_DOF], q[self._actuated_cols]])

    def object_pose_world(self) -> np.ndarray:
        """(7,) the object frame's pose: position [m], quaternion (w, x, y, z); an articulated
        object's root link (fixed on the table)."""
        if self.articulated:
            return _pose7(self.sim.art_links[0].entity_pose)
        return _pose7(self.sim.object.entity_pose)

    def part_poses_world(self) -> dict[str, np.ndarray]:
        """Part name -> (4, 4) pose in the world: ``"object"`` for a rigid object, every link (by
        its URDF name) of an articulated one."""
        if self.articulated:
            return {link.name: np.asarray(link.entity_pose.to_transformation_matrix(), np.float64)
                    for link in self.sim.art_links}
        return {"object": np.asarray(self.sim.object.entity_pose.to_transformation_matrix(), np.float64)}

    def hand_link_poses_world(self) -> dict[str, np.ndarray]:
        """Hand link name (the URDF's) -> (4, 4) pose of the link frame in the world: every link of
        the hand's articulation (the floating base's frames too), the frames of the hand model's
        collision geometry."""
        return {link.name: np.asarray(link.entity_pose.to_transformation_matrix(), np.float64)
                for link in self.sim.links}

    def joint_value(self) -> float:
        """The interactable joint's value [rad or m] (articulated objects)."""
        return float(self._values[-1])

    def lift_height_m(self) -> float:
        """The rise of the rigid object's centre of mass since the start [m]."""
        return float(self.sim._com_world()[2] - self.com0_world_m[2])

    def observation(self) -> RolloutObservation | ArticulationObservation:
        """What the rollout did so far, as the filter's verdict reads it (the last physics step's
        contacts are the final contacts)."""
        sim = self.sim
        common = dict(start_penetration_m=self.start_penetration_m, start_penetrating_links=list(self.start_links),
                      touched_links=sorted(self._touched), unstable=self.unstable, frames_run=self.frames,
                      steps_run=self.steps, sim_seconds=self.steps * sim.sim.timestep_s,
                      wall_seconds=time.perf_counter() - self._t0)
        if self.articulated:
            inter = self.meta["interactable"]
            return ArticulationObservation(
                object_name=self.label, moving_link=str(inter["link"]), joint_name=str(inter["joint"]),
                joint_type=str(inter["type"]), opening_sign=int(inter["opening_sign"]), closed=float(inter["closed"]),
                open_target=float(inter["open_target"]), lower=float(inter["lower"]), upper=float(inter["upper"]),
                joint_values=np.asarray(self._values, np.float64), key_frame_joint_value=self._key_value,
                final_contact_links=sorted(sim._touching(sim._moving_entity)),
                touched_other_links=sorted(self._other), max_link_speed_m_s=float(self._max_speed), **common)
        pose = sim.object.entity_pose
        quat = np.asarray(pose.q, np.float64)
        return RolloutObservation(
            start_com_world_m=self.com0_world_m, final_com_world_m=sim._com_world(),
            final_object_pos_world_m=np.asarray(pose.p, np.float64),
            final_object_quat_wxyz=quat if quat[0] >= 0 else -quat, key_frame_com_world_m=self._key_com,
            final_contact_links=sorted(sim._touching(OBJECT_ENTITY)), max_object_speed_m_s=float(self._max_speed),
            **common)
