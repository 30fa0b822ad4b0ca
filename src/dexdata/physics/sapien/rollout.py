"""The trajectory rollout core in SAPIEN 3 PhysX CPU (physics only): :class:`TrajectorySimulator`.

A trajectory drives the hand's ``sim_floating.urdf`` (six root joints, then the fingers) through a
sequence of control frames. The simulator loads a hand once and runs every rollout in its own
fresh scene (table, hand, object), turning a ``(F, 6 + A)`` array of per-frame drive targets and
an object into an observation: a rigid :class:`~dexdata.physics.types.SimObject` gives a
:class:`~dexdata.physics.types.RolloutObservation` (object poses, hand-object contacts,
penetration at the start, instability); an :class:`~dexdata.physics.types.ArticulatedSimObject`
(root fixed on the table) gives an :class:`~dexdata.physics.types.ArticulationObservation` (the
interactable joint's value per frame, hand contacts with the moving link, penetration at the
start, instability). It knows nothing about lifting or opening (the verdicts are
:mod:`dexdata.physics.tasks`); :func:`rollout_lift` / :func:`rollout_articulation` label one
trajectory on a simulator you already have.

Control runs at ``control_hz`` = 25 Hz, so each frame is held for ``1 / (control_hz * timestep_s)``
= 4 physics steps at 100 Hz. Frame 0 is also the initial state (qpos set to it, zero velocity).

Scene (see :class:`~dexdata.physics.params.RolloutParams` for every constant): the table is a
static box whose top is z = 0 (:func:`dexdata.physics.sapien.scene.add_table`); the hand is loaded
with its fixed base at the world origin, gravity off on every link, hand self-collision off, a
PD position drive on every joint (root joints stiff, fingers as
:class:`~dexdata.physics.params.SimTestParams`); mimic joint targets come from their source
joints in software (:meth:`HandKinematics.full_joint_values`). The object is a free rigid body of
its convex parts, mass 0.1 kg, gravity on; an articulated object is its URDF
(:func:`dexdata.physics.sapien.articulated.load_articulated`: root link fixed, passive joint
damping and friction, masses from its density, gravity on). Friction 1.0 (static = dynamic) on
hand, object and table. Docs: ``docs/simulate.md``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import sapien
import torch

from dexdata.hands.folders import SIM_FLOATING_URDF
from dexdata.hands.floating import FLOATING_JOINT_NAMES
from dexdata.physics.batch import articulation_item, lift_item
from dexdata.physics.cache import hand_model
from dexdata.physics.params import ArticulationParams, LiftParams, RolloutParams, SimParams
from dexdata.physics.sapien.articulated import load_articulated
from dexdata.physics.sapien.scene import (
    _CachingUrdfScene,
    add_convex_object,
    add_table,
    build_urdf,
    make_scene,
    pose_from_matrix,
    shape_extent,
)
from dexdata.physics.tasks import (
    REACH_MARGIN_M,
    articulation_result,
    check_rollout_targets,
    finger_chains,
    lift_decided,
    lift_result,
)
from dexdata.physics.types import (
    ROOT_DOF,
    ArticulatedSimObject,
    ArticulationObservation,
    ArticulationResult,
    LiftResult,
    RolloutObservation,
    SimObject,
    Trajectory,
    base_pose,
    check_articulated_object,
    check_object,
)

OBJECT_ENTITY = "dexdata_object"
OBJECT_LINK_PREFIX = OBJECT_ENTITY + "/"  # entity names of an articulated object's links: prefix + link name
TABLE_ENTITY = "table"
SELF_COLLISION_BIT = 1 << 31  # collision group 2 bit shared by every hand shape: no hand-hand pairs




class TrajectorySimulator:
    """A floating hand, a table and one object, in a fresh CPU scene for every rollout.

    Args:
        model_dir: the hand's ``hand_model`` step folder (``sim_floating.urdf``, ``model.json``).
        params: rollout constants. sim: simulator parameters (timestep, solver iterations).

    Rollouts do not depend on each other (same inputs, same result, whatever ran before): every
    rollout runs in a new PhysX scene (table, hand, object; about 1 ms: the hand's meshes stay in
    SAPIEN's cache and its URDF is parsed once per process and file version, :func:`build_urdf`),
    while the kinematics and the joint mapping are made once per instance. A used scene is not
    reset instead, because PhysX keeps state that teleporting bodies does not clear (contact pairs
    are re-created in an order that depends on the earlier rollouts): the same lift after another
    rollout in the same scene ended up to 3.4 mm away. The object is a rigid :class:`SimObject` or an
    :class:`ArticulatedSimObject` (:meth:`run` returns the matching observation).
    """

    def __init__(self, model_dir: str | Path, params: RolloutParams | None = None, sim: SimParams | None = None):
        self.params = params or RolloutParams()
        self.sim = sim or SimParams()
        model_dir = Path(model_dir)
        self.urdf = model_dir / SIM_FLOATING_URDF
        if not self.urdf.is_file():
            raise FileNotFoundError(f"{self.urdf}: the floating hand's simulation URDF is missing "
                                    f"(build the hand_model step first)")
        self.steps_per_frame = self._steps_per_frame()
        self.spec, self.model, self.kin = hand_model(model_dir, self.urdf)
        p = self.params
        self.material = sapien.physx.PhysxMaterial(p.friction, p.friction, 0.0)
        self._sapien_to_full: np.ndarray | None = None
        self._base_pose = np.eye(4)  # the floating base's pose for the next rollout
        self._build_scene()
        self.hand_reach_m = self._hand_reach()
        self.finger_of = finger_chains(self.spec, self.model)
        self.finger_links = set(self.finger_of)  # the links of dexdata.hands.derived.finger_links

    # -- setup ----------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        """A new scene with the table and the hand (no object)."""
        p = self.params
        self.scene = make_scene(self.sim)
        self.table = add_table(self.scene, self.material)
        self.robot = build_urdf(self.scene, self.urdf, True, (p.friction, p.friction, 0.0))
        if self.robot is None:
            raise ValueError(f"{self.urdf}: SAPIEN could not load the URDF")
        self.links = list(self.robot.links)  # keep the wrappers alive
        self.link_names = [link.name for link in self.links]
        if (OBJECT_ENTITY in self.link_names or TABLE_ENTITY in self.link_names
                or any(n.startswith(OBJECT_LINK_PREFIX) for n in self.link_names)):
            raise ValueError(f"{self.urdf}: a link is named {OBJECT_ENTITY!r} or {TABLE_ENTITY!r} or starts with "
                             f"{OBJECT_LINK_PREFIX!r}, which the filter's scene uses")
        self.hand_entities = frozenset(link.entity.name for link in self.links)
        # contact bodies -> names, by component (pybind11 hands back the same wrapper for a live
        # component, so a dict lookup replaces two entity-name reads per contact pair)
        self._hand_link_of = {link: link.entity.name for link in self.links}
        table = self.table.find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
        self._body_name = {table: TABLE_ENTITY}
        self._table_half_xy = np.asarray(table.collision_shapes[0].half_size, np.float64)[:2]  # centred at x = y = 0
        for link in self.links:
            link.disable_gravity = True
            if not p.hand_self_collision:
                for shape in link.collision_shapes:
                    g = list(shape.collision_groups)
                    shape.set_collision_groups([g[0], g[1], g[2] | SELF_COLLISION_BIT, g[3]])
        self.joints = list(self.robot.active_joints)
        names = [j.name for j in self.joints]
        if names[:ROOT_DOF] != list(FLOATING_JOINT_NAMES):
            raise ValueError(f"{self.urdf}: the first active joints are {names[:ROOT_DOF]}, expected the "
                             f"floating root joints {list(FLOATING_JOINT_NAMES)}")
        self._root_link = self.joints[ROOT_DOF - 1].child_link  # the hand's root link
        col = {n: i for i, n in enumerate(self.kin.joint_names)}
        missing = [n for n in names[ROOT_DOF:] if n not in col]
        if missing:
            raise ValueError(f"{self.urdf}: joints {missing} are not movable joints of hand {self.spec.name!r}")
        self._sapien_to_full = np.array([col[n] for n in names[ROOT_DOF:]], dtype=np.int64)
        self._set_drives()
        self.object: sapien.physx.PhysxRigidDynamicComponent | None = None
        self.articulation: sapien.physx.PhysxArticulation | None = None
        self.art_links: list = []  # the articulated object's links (entities named OBJECT_LINK_PREFIX + link)
        self._scene_used = False

    def _steps_per_frame(self) -> int:
        ratio = 1.0 / (self.params.control_hz * self.sim.timestep_s)
        steps = int(round(ratio))
        if steps < 1 or abs(ratio - steps) > 1e-6:
            raise ValueError(f"control_hz {self.params.control_hz} and timestep_s {self.sim.timestep_s}: a control "
                             f"frame must be a whole number of physics steps (got {ratio:.4f})")
        return steps

    def _set_drives(self) -> None:
        p = self.params
        for i, j in enumerate(self.joints):
            if i < 3:
                j.set_drive_property(p.root_stiffness_n_per_m, p.root_damping_n_s_per_m, p.root_force_limit_n)
            elif i < ROOT_DOF:
                j.set_drive_property(p.root_rot_stiffness_nm_per_rad, p.root_rot_damping_nm_s_per_rad,
                                     p.root_rot_force_limit_nm)
            else:
                j.set_drive_property(p.finger_stiffness, p.finger_damping, p.finger_force_limit)

    @property
    def num_actuated(self) -> int:
        return self.kin.num_actuated

    def joint_targets(self, targets: np.ndarray) -> np.ndarray:
        """(F, 6 + A) root + actuated targets -> (F, dof) values of SAPIEN's active joints
        (mimic joints from their sources)."""
        full = self.kin.full_joint_values(torch.as_tensor(targets[:, ROOT_DOF:], dtype=torch.float64)).numpy()
        return np.concatenate([targets[:, :ROOT_DOF], full[:, self._sapien_to_full]], axis=1)

    def _reset(self, qpos: np.ndarray, obj: SimObject) -> None:
        """A new scene (unless this one is unused) with ``obj`` at its start pose, the hand at ``qpos``."""
        if self._scene_used:
            self._build_scene()
        self._scene_used = True
        self.robot.set_root_pose(pose_from_matrix(self._base_pose))
        self.object = add_convex_object(self.scene, [np.asarray(v, np.float64) for v in obj.parts_obj_m],
                                        self.material, self.params.object_mass_kg, pose_from_matrix(obj.pose_world),
                                        name=OBJECT_ENTITY)
        self._body_name[self.object] = OBJECT_ENTITY
        self.object.linear_velocity = np.zeros(3, np.float32)
        self.object.angular_velocity = np.zeros(3, np.float32)
        self.robot.set_qpos(qpos.astype(np.float32))
        self.robot.set_qvel(np.zeros(len(qpos), np.float32))
        self._drive_to(qpos)

    def _reset_articulated(self, qpos: np.ndarray, obj: ArticulatedSimObject, meta: dict[str, Any]) -> None:
        """A new scene (unless this one is unused) with the articulated object (root fixed at its
        pose, the interactable joint at its start value) and the hand at ``qpos``."""
        if self._scene_used:
            self._build_scene()
        self._scene_used = True
        self.robot.set_root_pose(pose_from_matrix(self._base_pose))
        inter = meta["interactable"]
        art, _ = load_articulated(_CachingUrdfScene(self.scene), obj.folder,
                                  pose_from_matrix(np.asarray(obj.pose_world, np.float64)), material=self.material)
        self.articulation = art
        self.art_links = list(art.links)  # keep the wrappers alive
        for link in self.art_links:
            link.entity.name = OBJECT_LINK_PREFIX + link.name
            self._body_name[link] = link.entity.name
        names = [j.name for j in art.get_active_joints()]
        self._art_joint_index = names.index(inter["joint"])
        self._moving_entity = OBJECT_LINK_PREFIX + inter["link"]
        if self._moving_entity not in {link.entity.name for link in self.art_links}:
            raise ValueError(f"{obj.folder}: interactable link {inter['link']!r} not found in the loaded articulation")
        if obj.joint_value is not None:
            q = np.asarray(art.get_qpos(), np.float32).copy()
            q[self._art_joint_index] = float(obj.joint_value)
            art.set_qpos(q)
        art.set_qvel(np.zeros(len(names), np.float32))
        self.robot.set_qpos(qpos.astype(np.float32))
        self.robot.set_qvel(np.zeros(len(qpos), np.float32))
        self._drive_to(qpos)

    def _joint_value(self) -> float:
        return float(np.asarray(self.articulation.get_qpos(), np.float64)[self._art_joint_index])

    def _drive_to(self, q: Sequence[float]) -> None:
        """Set every active joint's drive target (``q``: SAPIEN's active-joint order)."""
        for j, t in zip(self.joints, q):
            j.set_drive_target(t)

    def _com_world(self) -> np.ndarray:
        pose = self.object.entity_pose * self.object.cmass_local_pose
        return np.asarray(pose.p, dtype=np.float64)

    def _hand_reach(self) -> float:
        """An upper bound [m] on the distance from the hand's root link origin (the child of
        ``floating_rz_joint``) to any point of its collision shapes, in every joint configuration:
        down each chain the joint offsets add up (``|pose_in_parent| + |pose_in_child|``, plus the
        travel of a prismatic joint; triangle inequality), then the link's farthest shape point.
        inf when a shape type is not handled or a link above the root has shapes."""
        root = self._root_link
        reach = {root.name: 0.0}
        bound = 0.0
        for link in self.links:  # parents come before their children
            if link.name not in reach:
                parent = link.parent
                if parent is None or parent.name not in reach:  # the base and the floating dummies
                    if link.collision_shapes:
                        return float("inf")
                    continue
                j = link.joint
                d = reach[parent.name] + float(np.linalg.norm(j.pose_in_parent.p) + np.linalg.norm(j.pose_in_child.p))
                if j.type == "prismatic":
                    d += float(np.abs(np.asarray(j.limit, np.float64)).max())
                reach[link.name] = d
            for shape in link.collision_shapes:
                bound = max(bound, reach[link.name] + shape_extent(shape))
        return bound

    def _lift_decided(self, f: int, frames: int, com0_z: float, rise_m: float, root_z_later: float,
                      object_radius_m: float) -> str | None:
        """Why the rest of a rigid-object rollout cannot change its verdict after frame ``f``, or
        None. All of:

        * the hand cannot touch the object again: its lowest point, bounded by the root's height
          (now, and the lowest root target of the frames left, ``root_z_later``) minus
          :attr:`hand_reach_m` and ``REACH_MARGIN_M`` (tracking lag, motion between targets), stays
          above the highest the object's top can get: the centre of mass with all its kinetic
          energy turned into height, plus the object's radius about it (``object_radius_m``);
        * that centre-of-mass height is below ``com0_z + rise_m`` (the caller's verdict needs the
          object that high at the end; with no hand, only gravity and the table act on it);
        * the object cannot become unstable: with all of its energy above the table top as speed
          it stays below ``max_object_speed_m_s``, and it cannot leave the table early enough to
          fall to that speed before the end (straight down from its bound speed, ``t_fall``).

        ``DECIDE_SLACK_M`` keeps every comparison clear of the solver's small energy errors
        (penetration recovery). Then the last step has no touch, no later step can have one, the
        centre of mass ends below the needed rise and the object's state stays finite (and so does
        the hand's, driven in free space): the verdict of the full rollout is the verdict now."""
        g = float(np.linalg.norm(self.scene.physx_system.config.gravity))
        hand_low = min(float(self._root_link.entity_pose.p[2]), root_z_later) - self.hand_reach_m - REACH_MARGIN_M
        body = self.object
        pose = body.entity_pose * body.cmass_local_pose
        com = np.asarray(pose.p, np.float64)
        v = np.asarray(body.linear_velocity, np.float64)
        w_body = pose.to_transformation_matrix()[:3, :3].T @ np.asarray(body.angular_velocity, np.float64)
        inertia = np.asarray(body.inertia, np.float64)  # principal moments, cmass frame
        time_left_s = (frames - 1 - f) * self.steps_per_frame * self.sim.timestep_s
        return lift_decided(com, v, w_body, inertia, body.mass, g, hand_low, time_left_s, com0_z, rise_m,
                            object_radius_m, self._table_half_xy, self.params.max_object_speed_m_s, f, frames)

    # -- contacts -------------------------------------------------------------------------------
    def _hand_separations(self, with_table: bool = True, known: Mapping[str, set[str]] | None = None,
                          known_other: set[str] | None = None) -> dict[str, dict[str, float]]:
        """Per body the hand has contacts with (entity name: the rigid object, an object link, the
        table), per hand link, the smallest separation [m], last step. ``with_table=False`` leaves
        the hand-table pairs out (only the first step's penetration check needs them).

        ``known`` (body -> hand links; ``known_other`` for the bodies it does not name) leaves out
        the pairs of links already known to have touched that body: a step after the first only
        adds touches to a union, so those links' separations change nothing and their contact
        points need not be read (most of the points once the hand holds the object)."""
        out: dict[str, dict[str, float]] = {}
        hand, names = self._hand_link_of, self._body_name
        for c in self.scene.physx_system.get_contacts():
            b0, b1 = c.bodies
            a = hand.get(b0)
            if a is None:
                a, other = hand.get(b1), b0
                if a is None:
                    continue
            elif b1 in hand:
                continue
            else:
                other = b1
            body = names.get(other)
            if body is None:
                body = other.entity.name
            if not with_table and body == TABLE_ENTITY:
                continue
            if known is not None:
                skip = known.get(body, known_other)
                if skip is not None and a in skip:
                    continue
            points = c.points
            if not points:
                continue
            sep = min(pt.separation for pt in points)
            into = out.get(body)
            if into is None:
                out[body] = {a: sep}
            else:
                into[a] = min(sep, into.get(a, np.inf))
        return out

    def _touching(self, body: str) -> set[str]:
        """Hand links within ``touch_distance_m`` of ``body`` (an entity name) in the last step."""
        touch = self.params.touch_distance_m
        return {n for n, s in self._hand_separations(False).get(body, {}).items() if s <= touch}

    def _hand_contacts(self, with_table: bool = True) -> tuple[dict[str, float], dict[str, float]]:
        """Per hand link, the smallest separation [m] to the object and to the table, last step."""
        seps = self._hand_separations(with_table)
        return seps.get(OBJECT_ENTITY, {}), seps.get(TABLE_ENTITY, {})

    # -- rollout --------------------------------------------------------------------------------
    def _check_targets(self, targets: np.ndarray) -> np.ndarray:
        return check_rollout_targets(targets, self.num_actuated)

    def run(self, targets: np.ndarray, obj: "SimObject | ArticulatedSimObject",
            key_frame: int | None = None, base_pose_world: np.ndarray | None = None,
            stop_below_rise_m: float | None = None) -> "RolloutObservation | ArticulationObservation":
        """Drive the hand through ``targets`` (F, 6 + A) (one row per control frame, row 0 also the
        initial state) with ``obj`` at its start pose; see :class:`RolloutObservation` (a rigid
        object) or :class:`ArticulationObservation` (an articulated one, :meth:`run_articulated`).

        ``stop_below_rise_m`` (rigid objects): the rise of the object's centre of mass [m] that the
        caller's verdict needs at the end (the lift task: ``lift_height_m - lift_tolerance_m``).
        Given, the rollout stops after a frame at which the object provably ends lower and the
        hand can no longer touch it (:meth:`_lift_decided`); every observation field a verdict
        reads is then what the full rollout would give, except the final pose and speed (those of
        the last frame run)."""
        if isinstance(obj, ArticulatedSimObject):
            return self.run_articulated(targets, obj, key_frame, base_pose_world)
        self._base_pose = base_pose(base_pose_world)
        t0 = time.perf_counter()
        check_object(obj)
        targets = self._check_targets(targets)
        q = self.joint_targets(targets)
        self._reset(q[0], obj)
        rows = q.tolist()
        touch = self.params.touch_distance_m
        com0 = self._com_world()
        n_frames = len(q)
        if stop_below_rise_m is not None and n_frames > 1 and np.isfinite(self.hand_reach_m):
            base = self._base_pose
            root_z = targets[:, :3] @ base[2, :3] + base[2, 3]  # the root targets' world heights
            root_z_later = np.append(np.minimum.accumulate(root_z[::-1])[::-1][1:], np.inf)  # after each frame
            com_obj = np.asarray(self.object.cmass_local_pose.p, np.float64)
            radius = max(float(np.linalg.norm(np.asarray(v, np.float64) - com_obj, axis=1).max())
                         for v in obj.parts_obj_m)
            # a hand that cannot clear the table top cannot clear the object either: no check needed
            check = root_z_later - self.hand_reach_m - REACH_MARGIN_M > 0.0
        else:
            check = np.zeros(n_frames, bool)
        stopped = None
        touched: set[str] = set()
        start_pen, start_links = 0.0, []
        key_com, max_speed, unstable = None, 0.0, None
        steps = frames_run = 0
        step = self.scene.physx_system.step
        for f in range(n_frames):
            self._drive_to(rows[f])
            for _ in range(self.steps_per_frame):
                step()
                steps += 1
                if steps == 1:  # contacts of the initial state: the penetration check, the first touches
                    obj_sep, table_sep = self._hand_contacts()
                    touched.update(n for n, s in obj_sep.items() if s <= touch)
                    start_pen, start_links = self._start_penetration(obj_sep, table_sep)
                    if start_links:
                        break
                else:  # only new touches change the union (the last step's touches are read below)
                    seps = self._hand_separations(False, {OBJECT_ENTITY: touched}).get(OBJECT_ENTITY)
                    if seps:
                        touched.update(n for n, s in seps.items() if s <= touch)
            frames_run = f + 1
            if start_links:
                break
            unstable, speed = self._instability()
            max_speed = max(max_speed, speed) if math.isfinite(speed) else max_speed
            if unstable is not None:
                unstable = f"frame {f}: {unstable}"
                break
            if f == key_frame:
                key_com = self._com_world()
            if check[f] and not self._touching(OBJECT_ENTITY):
                stopped = self._lift_decided(f, n_frames, float(com0[2]), float(stop_below_rise_m),
                                             float(root_z_later[f]), radius)
                if stopped is not None:
                    stopped = f"frame {f}: {stopped}"
                    break
        final = self._touching(OBJECT_ENTITY)  # in the last step run: no step since
        pose = self.object.entity_pose
        quat = np.asarray(pose.q, np.float64)
        return RolloutObservation(
            start_com_world_m=com0, final_com_world_m=self._com_world(),
            final_object_pos_world_m=np.asarray(pose.p, np.float64),
            final_object_quat_wxyz=quat if quat[0] >= 0 else -quat,
            key_frame_com_world_m=key_com, start_penetration_m=start_pen,
            start_penetrating_links=start_links, touched_links=sorted(touched), final_contact_links=sorted(final),
            max_object_speed_m_s=float(max_speed), unstable=unstable, frames_run=frames_run, steps_run=steps,
            sim_seconds=steps * self.sim.timestep_s, wall_seconds=time.perf_counter() - t0, stopped_early=stopped,
        )

    def run_articulated(self, targets: np.ndarray, obj: ArticulatedSimObject,
                        key_frame: int | None = None, base_pose_world: np.ndarray | None = None,
                        ) -> ArticulationObservation:
        """Drive the hand through ``targets`` (F, 6 + A) with the articulated object ``obj`` (root
        fixed at its pose, the interactable joint at its start value); see
        :class:`ArticulationObservation`."""
        self._base_pose = base_pose(base_pose_world)
        t0 = time.perf_counter()
        meta = check_articulated_object(obj)
        inter = meta["interactable"]
        targets = self._check_targets(targets)
        q = self.joint_targets(targets)
        self._reset_articulated(q[0], obj, meta)
        rows = q.tolist()
        moving, touch = self._moving_entity, self.params.touch_distance_m
        values = [self._joint_value()]
        touched: set[str] = set()
        other: set[str] = set()
        start_pen, start_links = 0.0, []
        key_value, max_speed, unstable = None, 0.0, None
        steps = frames_run = 0
        step = self.scene.physx_system.step
        for f in range(len(q)):
            self._drive_to(rows[f])
            for _ in range(self.steps_per_frame):
                step()
                steps += 1
                first = steps == 1  # contacts of the initial state: the penetration check too
                seps = self._hand_separations() if first else self._hand_separations(False, {moving: touched}, other)
                for body, sep in seps.items():  # only new touches change the unions
                    if body == moving:
                        touched.update(n for n, s in sep.items() if s <= touch)
                    elif body.startswith(OBJECT_LINK_PREFIX):
                        other.update(n for n, s in sep.items() if s <= touch)
                if first:
                    start_pen, start_links = self._deepest_overlap(list(seps.values()))
                    if start_links:
                        break
            frames_run = f + 1
            if start_links:
                break
            values.append(self._joint_value())
            unstable, speed = self._articulation_instability()
            max_speed = max(max_speed, speed) if math.isfinite(speed) else max_speed
            if unstable is not None:
                unstable = f"frame {f}: {unstable}"
                break
            if f == key_frame:
                key_value = values[-1]
        final = self._touching(moving)  # in the last step run: no step since
        return ArticulationObservation(
            object_name=obj.label, moving_link=str(inter["link"]), joint_name=str(inter["joint"]),
            joint_type=str(inter["type"]), opening_sign=int(inter["opening_sign"]), closed=float(inter["closed"]),
            open_target=float(inter["open_target"]), lower=float(inter["lower"]), upper=float(inter["upper"]),
            joint_values=np.asarray(values, np.float64), key_frame_joint_value=key_value,
            start_penetration_m=start_pen, start_penetrating_links=start_links, touched_links=sorted(touched),
            final_contact_links=sorted(final), touched_other_links=sorted(other),
            max_link_speed_m_s=float(max_speed), unstable=unstable, frames_run=frames_run, steps_run=steps,
            sim_seconds=steps * self.sim.timestep_s, wall_seconds=time.perf_counter() - t0,
        )

    def _deepest_overlap(self, seps: Sequence[Mapping[str, float]]) -> tuple[float, list[str]]:
        """(deepest overlap [m] of a hand link with any of the bodies, 0 if none; links deeper than
        the tolerance): ``seps`` are per-body {hand link: separation} maps."""
        depth: dict[str, float] = {}
        for sep in seps:
            for n, s in sep.items():
                depth[n] = max(depth.get(n, -np.inf), -s)
        deepest = max([0.0, *depth.values()])
        return float(deepest), sorted(n for n, d in depth.items() if d > self.params.start_penetration_tol_m)

    def _start_penetration(self, obj_sep: dict[str, float], table_sep: dict[str, float]) -> tuple[float, list[str]]:
        """(deepest hand-object/table overlap [m], 0 if none; links deeper than the tolerance)."""
        return self._deepest_overlap([obj_sep, table_sep])

    def _articulation_instability(self) -> tuple[str | None, float]:
        """(why the state is exploded or None, the fastest object link's speed [m/s])."""
        qpos = np.asarray(self.robot.get_qpos(), np.float64)
        art_q = np.asarray(self.articulation.get_qpos(), np.float64)
        speeds, finite = {}, np.all(np.isfinite(qpos)) and np.all(np.isfinite(art_q))
        for link in self.art_links:
            pose = link.entity_pose
            speeds[link.name] = float(np.linalg.norm(np.asarray(link.linear_velocity, np.float64)))
            finite = finite and np.all(np.isfinite(pose.p)) and np.all(np.isfinite(pose.q))
        name, speed = max(speeds.items(), key=lambda kv: np.inf if np.isnan(kv[1]) else kv[1])  # NaN first
        if not (finite and np.isfinite(speed)):
            return "non-finite hand or object state", speed
        if speed > self.params.max_object_speed_m_s:
            return f"object link {name!r} speed {speed:.1f} m/s > {self.params.max_object_speed_m_s:g} m/s", speed
        return None, speed

    def _instability(self) -> tuple[str | None, float]:
        """(why the state is exploded or None, the object's speed [m/s])."""
        isfinite = np.isfinite
        pose = self.object.entity_pose
        vel = np.asarray(self.object.get_linear_velocity(), np.float64)
        speed = math.sqrt(float(vel @ vel))  # = np.linalg.norm(vel), bit for bit
        if not (isfinite(self.robot.get_qpos()).all() and isfinite(pose.p).all() and isfinite(pose.q).all()
                and math.isfinite(speed)):
            return "non-finite hand or object state", speed
        if speed > self.params.max_object_speed_m_s:
            return f"object speed {speed:.1f} m/s > {self.params.max_object_speed_m_s:g} m/s", speed
        return None, speed


def rollout_lift(simulator: TrajectorySimulator, trajectory: Trajectory | Mapping[str, Any], obj: SimObject,
                 params: LiftParams | None = None, label: str = "trajectory") -> LiftResult:
    """Simulate one lift trajectory on an existing simulator and label it."""
    params = params or LiftParams()
    traj = Trajectory.coerce(trajectory)
    item = lift_item(traj, obj, simulator.num_actuated, simulator.spec.name, params, simulator.params, label)
    obs = simulator.run(item.targets, item.obj, key_frame=item.key_frame, base_pose_world=item.base_pose_world,
                        stop_below_rise_m=item.stop_below_rise_m)
    return lift_result(obs, traj, params, simulator.finger_of)


def rollout_articulation(simulator: TrajectorySimulator, trajectory: Trajectory | Mapping[str, Any],
                         obj: ArticulatedSimObject, params: ArticulationParams | None = None,
                         label: str = "trajectory") -> ArticulationResult:
    """Simulate one articulation trajectory on an existing simulator and label it."""
    params = params or ArticulationParams()
    traj = Trajectory.coerce(trajectory)
    item = articulation_item(traj, obj, simulator.num_actuated, simulator.spec.name, params, simulator.params, label)
    obs = simulator.run_articulated(item.targets, item.obj, key_frame=item.key_frame,
                                    base_pose_world=item.base_pose_world)
    return articulation_result(obs, traj, params, simulator.finger_of)
