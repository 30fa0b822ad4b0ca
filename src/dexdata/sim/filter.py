"""Simulator filter of floating-hand trajectories (SAPIEN 3 PhysX CPU, physics only).

A trajectory drives the hand's ``sim_floating.urdf`` (six root joints, then the fingers) through a
sequence of control frames; the filter replays it in physics and labels it. Two tasks, lift and
articulation, share the rollout core; a GPU runner could reuse the task and batch layers:

1. **Rollout core** (task-agnostic): :class:`TrajectorySimulator` loads a hand once and runs
   every rollout in its own fresh scene (table, hand, object), turning a ``(F, 6 + A)`` array of
   per-frame drive targets and an object into an observation. A rigid :class:`SimObject` gives a
   :class:`RolloutObservation` (object poses, hand-object contacts, penetration at the start,
   instability); an :class:`ArticulatedSimObject` (a ``dexdata.assets.articulated`` folder, root
   fixed on the table) gives an :class:`ArticulationObservation` (the interactable joint's value
   per frame, hand contacts with the moving link, penetration at the start, instability). It
   knows nothing about lifting or opening.
2. **Tasks** (pure numpy, no SAPIEN): lift, :func:`lift_targets` (the trajectory's frames, then
   the last frame held for ``hold_time_s``) and :func:`lift_verdict` (observation -> success and
   failure reason); articulation, :func:`articulation_targets` and :func:`articulation_verdict`.
3. **Batch**: :func:`simulate_lift` / :func:`simulate_articulation` (one simulator per hand, many
   rollouts) and :func:`results_table` / :func:`articulation_results_table` (pyarrow tables, units
   in the column names).

Trajectory format (:class:`Trajectory`): ``frames`` float32 (T, 6 + A): per control frame the drive
targets root x, y, z [m, world], root rx, ry, rz [rad, intrinsic x-y-z, the ``floating_r*_joint``
values of :func:`dexdata.hands.kinematics.floating_root_values`], then the A actuated joints in
``HandKinematics.actuated_names`` order [rad or m]; ``key_frame`` is the frame where the grasp key
pose is reached. Control runs at ``control_hz`` = 25 Hz, so each frame is held for
``1 / (control_hz * timestep_s)`` = 4 physics steps at 100 Hz. Frame 0 is also the initial state
(qpos set to it, zero velocity).

Scene (see :class:`RolloutParams` for every constant): the table is a static box whose top is
z = 0 (:func:`dexdata.sim.physx.add_table`); the hand is loaded with its fixed base at the world
origin, gravity off on every link, hand self-collision off, a PD position drive on every joint
(root joints stiff, fingers as :class:`dexdata.metrics.sim_test.SimTestParams`); mimic joint
targets come from their source joints in software (:meth:`HandKinematics.full_joint_values`).
The object is a free rigid body of its convex parts, mass 0.1 kg, gravity on; an articulated
object is its URDF (:func:`dexdata.assets.articulated.load_articulated`: root link fixed, passive
joint damping and friction, masses from its density, gravity on). Friction 1.0 (static = dynamic)
on hand, object and table. Docs: ``docs/simulate.md``.

Frames and units: ``_world`` is the world frame (z up, table top at z = 0); ``_obj`` the object
frame; lengths in metres, angles in radians, quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import sapien
import torch
from scipy.spatial.transform import Rotation

from dexdata.config import from_config
from dexdata.metrics.sim_test import SimTestParams
from dexdata.sim.physx import SimParams, add_convex_object, add_table, make_scene, pose_from_matrix

ROOT_DOF = 6
FAILURE_REASONS = ("ok", "penetration_at_start", "never_touched", "dropped", "few_fingers", "unstable")
ARTICULATION_FAILURE_REASONS = ("ok", "penetration_at_start", "never_touched", "not_opened", "few_fingers",
                                "unstable")
OBJECT_ENTITY = "dexdata_object"
OBJECT_LINK_PREFIX = OBJECT_ENTITY + "/"  # entity names of an articulated object's links: prefix + link name
TABLE_ENTITY = "table"
SELF_COLLISION_BIT = 1 << 31  # collision group 2 bit shared by every hand shape: no hand-hand pairs


# -- parameters ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class RolloutParams:
    """Constants of the rollout core (task-agnostic).

    Finger drives and friction default to :class:`SimTestParams` (the grasp test). The root drives
    must carry the hand and a 0.1 kg object through a lift with little lag: 1e4 N/m gives 0.1 mm of
    sag under the object's 0.98 N weight, 1e3 N m/rad 1e-4 rad under its ~0.1 N m moment; the
    dampings are about critical for the ~0.3 kg hand (the dummy floating links weigh 1 g each).
    """

    control_hz: float = 25.0
    friction: float = SimTestParams.friction  # static = dynamic, hand, object and table
    object_mass_kg: float = SimTestParams.object_mass_kg
    finger_stiffness: float = SimTestParams.stiffness  # N m / rad (N / m for prismatic joints)
    finger_damping: float = SimTestParams.damping  # N m s / rad
    finger_force_limit: float = SimTestParams.force_limit  # N m
    root_stiffness_n_per_m: float = 1.0e4
    root_damping_n_s_per_m: float = 200.0
    root_force_limit_n: float = 1.0e3
    root_rot_stiffness_nm_per_rad: float = 1.0e3
    root_rot_damping_nm_s_per_rad: float = 20.0
    root_rot_force_limit_nm: float = 1.0e2
    hand_self_collision: bool = False
    touch_distance_m: float = 0.0005  # a contact point this close (or penetrating) is a touch
    start_penetration_tol_m: float = 0.002  # deeper hand-object/table overlap at frame 0 fails
    max_object_speed_m_s: float = 10.0  # faster means the solver exploded
    stop_when_decided: bool = True  # lift: stop once the object provably ends low, out of the hand's reach

    @classmethod
    def from_config(cls, cfg: dict) -> "RolloutParams":
        return from_config(cls, cfg)


@dataclass(frozen=True)
class LiftParams:
    """The lift task's verdict (the Dex1B rule: raised >= 0.4 m, >= 2 fingers in contact at the end).

    Success when the object's centre of mass ends at least ``lift_height_m - lift_tolerance_m``
    above where it started (the tolerance absorbs the hand's tracking lag and the object slipping a
    few cm in the grasp; a trajectory that lifts the key pose by exactly ``lift_height_m`` then
    passes) and at least ``min_contact_fingers`` distinct fingers touch it in the final physics step.
    ``count_fingers_by``: ``"link"`` (each finger link counts, the default) or ``"chain"`` (links of
    the same finger, palm to fingertip, count once). The last frame is held ``hold_time_s`` before
    judging, so that an object that is not held falls.
    """

    hold_time_s: float = 0.5
    lift_height_m: float = 0.4
    lift_tolerance_m: float = 0.05
    min_contact_fingers: int = 2
    count_fingers_by: str = "link"

    def __post_init__(self):
        if self.count_fingers_by not in ("link", "chain"):
            raise ValueError(f"LiftParams.count_fingers_by: {self.count_fingers_by!r} is not 'link' or 'chain'")

    @classmethod
    def from_config(cls, cfg: dict) -> "LiftParams":
        return from_config(cls, cfg)


@dataclass(frozen=True)
class ArticulationParams:
    """The articulation task's verdict (the Dex1B rule: the interactable joint opened >= 0.5 rad or
    the drawer's target distance, >= 2 fingers in contact with the moving link at the end).

    The opening is the joint's value at the end of the hold minus at the start, times the object's
    ``opening_sign``. Required (:func:`required_opening`): revolute ``open_rad``, or the room from
    the closed value to the joint limit when that is smaller; prismatic ``open_m``, or the
    object's ``open_target - closed`` when that is smaller (a drawer with a short travel: 80% of
    it). ``min_contact_fingers`` / ``count_fingers_by`` as :class:`LiftParams`, counted on the
    moving link's contacts in the final physics step. The last frame is held ``hold_time_s``
    before judging, so that a lid that is not held falls back.
    """

    hold_time_s: float = 0.3
    open_rad: float = 0.5
    open_m: float = 0.1
    min_contact_fingers: int = 2
    count_fingers_by: str = "link"

    def __post_init__(self):
        if self.count_fingers_by not in ("link", "chain"):
            raise ValueError(f"ArticulationParams.count_fingers_by: {self.count_fingers_by!r} is not 'link' or 'chain'")
        if not (self.open_rad > 0 and self.open_m > 0 and self.hold_time_s >= 0):
            raise ValueError(f"ArticulationParams: open_rad ({self.open_rad}) and open_m ({self.open_m}) must be > 0 "
                             f"and hold_time_s ({self.hold_time_s}) >= 0")

    @classmethod
    def from_config(cls, cfg: dict) -> "ArticulationParams":
        return from_config(cls, cfg)


# -- inputs -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trajectory:
    """One hand trajectory: ``frames`` (T, 6 + A) drive targets (module docstring), ``key_frame``,
    and ``base_pose_world``: the (4, 4) pose of the floating hand's fixed base link, the frame the
    root targets are expressed in (None: the world frame). A trajectory planner picks a base per
    trajectory (e.g. the key pose's rotation) so its root angles stay far from the x-y-z joints'
    gimbal lock (ry = +-pi/2)."""

    frames: np.ndarray
    key_frame: int
    base_pose_world: np.ndarray | None = None

    @classmethod
    def coerce(cls, value: "Trajectory | Mapping[str, Any]") -> "Trajectory":
        """A Trajectory from itself or a mapping with ``frames`` and ``key_frame``."""
        if isinstance(value, Trajectory):
            return value
        if isinstance(value, Mapping) and "frames" in value and "key_frame" in value:
            base = value.get("base_pose_world")
            return cls(frames=np.asarray(value["frames"]), key_frame=int(value["key_frame"]),
                       base_pose_world=None if base is None else np.asarray(base, np.float64))
        raise TypeError(f"a trajectory must be a Trajectory or a mapping with 'frames' and 'key_frame', "
                        f"got {type(value).__name__}")


@dataclass(frozen=True)
class SimObject:
    """A rigid object: convex parts (vertices in the object frame, m) and its start pose (4, 4)."""

    parts_obj_m: tuple[np.ndarray, ...]
    pose_world: np.ndarray  # (4, 4) object frame -> world
    name: str = "object"

    @classmethod
    def from_pos_quat(cls, parts_obj_m: Sequence[np.ndarray], pos_world_m, quat_wxyz_world,
                      name: str = "object") -> "SimObject":
        """From a position [m] and a unit quaternion (w, x, y, z), both in the world frame."""
        q = np.asarray(quat_wxyz_world, np.float64).reshape(4)
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        pose[:3, 3] = np.asarray(pos_world_m, np.float64).reshape(3)
        return cls(tuple(np.asarray(p, np.float64) for p in parts_obj_m), pose, name)

    @classmethod
    def from_coacd_dir(cls, coacd_dir: str | Path, scale_m: float, pos_world_m, quat_wxyz_world,
                       name: str | None = None) -> "SimObject":
        """From an asset ``coacd`` step folder (unit-radius parts, times ``scale_m``) and a pose,
        e.g. a row of ``stable_poses.parquet`` (``pos_table_m``, ``quat_wxyz_table``; the table
        frame is the world frame here). The parts are read once per process and file version
        (a shard has many rows of one object)."""
        parts = _convex_parts(Path(coacd_dir))
        if not parts:
            raise FileNotFoundError(f"{coacd_dir}: no part_*.obj convex parts (run the coacd step first)")
        return cls.from_pos_quat([p * float(scale_m) for p in parts], pos_world_m, quat_wxyz_world,
                                 name or f"{Path(coacd_dir).parent.name}@{scale_m:g}")


@dataclass(frozen=True)
class ArticulatedSimObject:
    """An articulated object: a ``dexdata.assets.articulated`` folder (``articulation.json``,
    ``mobility.urdf``, convex parts), its object frame's pose in the world (4, 4), and the
    interactable joint's start value (rad or m; None: its ``closed`` value).

    The root link is fixed to the world at ``pose_world``. The object frame's z = 0 is the bottom
    of the closed object, so a pose with translation z = 0 and a rotation about z rests it on the
    table top (:meth:`on_table`). Every other movable joint starts at its ``initial`` value.
    """

    folder: str | Path
    pose_world: np.ndarray  # (4, 4) object frame -> world
    joint_value: float | None = None
    name: str | None = None  # default: the folder's name

    @property
    def label(self) -> str:
        return self.name or Path(self.folder).name

    @classmethod
    def on_table(cls, folder: str | Path, x_m: float = 0.0, y_m: float = 0.0, yaw_rad: float = 0.0,
                 joint_value: float | None = None, name: str | None = None) -> "ArticulatedSimObject":
        """Resting on the table top: object frame at (x, y, 0), turned by ``yaw_rad`` about world z."""
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_euler("z", float(yaw_rad)).as_matrix()
        pose[:3, 3] = [float(x_m), float(y_m), 0.0]
        return cls(folder, pose, joint_value, name)


def _base_pose(base_pose_world) -> np.ndarray:
    """The floating base's pose (4, 4); identity for None; ValueError unless a proper rigid pose."""
    if base_pose_world is None:
        return np.eye(4)
    _check_pose("trajectory base", base_pose_world)
    return np.asarray(base_pose_world, np.float64)


def _check_pose(what: str, pose_world) -> None:
    pose = np.asarray(pose_world, np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{what}: pose_world must be a finite (4, 4) matrix, got shape {pose.shape}")
    rot = pose[:3, :3]
    if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-4 or np.linalg.det(rot) < 0:
        raise ValueError(f"{what}: pose_world's rotation is not a proper rotation matrix")


def check_object(obj: SimObject) -> None:
    """Raise ValueError naming the object when its parts or pose are unusable."""
    if not obj.parts_obj_m:
        raise ValueError(f"object {obj.name!r}: no convex parts")
    for i, part in enumerate(obj.parts_obj_m):
        part = np.asarray(part)
        if part.ndim != 2 or part.shape[1] != 3 or len(part) < 4:
            raise ValueError(f"object {obj.name!r}: part {i} has shape {part.shape}, expected (N >= 4, 3) vertices")
        if not np.all(np.isfinite(part)):
            raise ValueError(f"object {obj.name!r}: part {i} has non-finite vertices")
    _check_pose(f"object {obj.name!r}", obj.pose_world)


def check_articulated_object(obj: ArticulatedSimObject) -> dict[str, Any]:
    """The object's validated ``articulation.json`` content (its ``interactable`` block names the
    moving link and joint).

    Raises:
        TypeError: not an :class:`ArticulatedSimObject`.
        FileNotFoundError: the folder, its ``articulation.json`` or a file it lists is missing
            (the message names the path).
        ValueError: invalid metadata, pose or start joint value (the message names the object).
    """
    from dexdata.assets.articulated import read_articulation

    if not isinstance(obj, ArticulatedSimObject):
        raise TypeError(f"an articulated object must be an ArticulatedSimObject, got {type(obj).__name__}")
    folder = Path(obj.folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"articulated object {obj.label!r}: folder {folder} does not exist "
                                f"(write it with dexdata.assets.articulated.write_articulated)")
    meta = read_articulation(folder)
    _check_pose(f"articulated object {obj.label!r}", obj.pose_world)
    inter = meta["interactable"]
    if obj.joint_value is not None:
        v = float(obj.joint_value)
        lo, up = float(inter["lower"]), float(inter["upper"])
        if not (np.isfinite(v) and lo - 1e-9 <= v <= up + 1e-9):
            raise ValueError(f"articulated object {obj.label!r}: joint_value {v} of joint {inter['joint']!r} is "
                             f"outside its range [{lo}, {up}] ({inter['unit']})")
    return meta


def check_trajectory(traj: Trajectory, num_actuated: int, hand: str, label: str = "trajectory") -> np.ndarray:
    """The trajectory's frames as float64 (T, 6 + A); ValueError naming what is wrong."""
    frames = np.asarray(traj.frames)
    width = ROOT_DOF + num_actuated
    if frames.ndim != 2:
        raise ValueError(f"{label}: frames must be 2-D (T, {width}), got shape {frames.shape}")
    if frames.shape[1] != width:
        raise ValueError(f"{label}: frames have {frames.shape[1]} columns, expected 6 + {num_actuated} = {width} "
                         f"(root x, y, z, rx, ry, rz, then the actuated joints of hand {hand!r})")
    if frames.shape[0] < 1:
        raise ValueError(f"{label}: no frames")
    bad = ~np.isfinite(frames)
    if bad.any():
        rows, cols = np.nonzero(bad)
        raise ValueError(f"{label}: {int(bad.sum())} non-finite values in frames (first at frame {rows[0]}, "
                         f"column {cols[0]})")
    if not 0 <= int(traj.key_frame) < frames.shape[0]:
        raise ValueError(f"{label}: key_frame {traj.key_frame} is outside the {frames.shape[0]} frames")
    return frames.astype(np.float64)


# -- rollout core -------------------------------------------------------------------------------
@dataclass
class RolloutObservation:
    """What one rollout did, task-agnostic (positions [m] in the world frame).

    ``touched_links`` / ``final_contact_links``: hand links (sorted) with a contact point within
    ``touch_distance_m`` of the object at any physics step / at the last one.
    ``start_penetration_m``: deepest hand-object or hand-table overlap at the first step (0 if none).
    ``unstable``: why the state was judged exploded, or None. A rollout stops early on a start
    penetration or an instability (``frames_run`` < the number of target frames), and, when the
    caller passes ``stop_below_rise_m``, once its outcome is decided (``stopped_early`` says at
    which frame and why; the final pose and speed are then those of the last frame run).
    """

    start_com_world_m: np.ndarray
    final_com_world_m: np.ndarray
    final_object_pos_world_m: np.ndarray
    final_object_quat_wxyz: np.ndarray
    key_frame_com_world_m: np.ndarray | None
    start_penetration_m: float
    start_penetrating_links: list[str]
    touched_links: list[str]
    final_contact_links: list[str]
    max_object_speed_m_s: float
    unstable: str | None
    frames_run: int
    steps_run: int
    sim_seconds: float
    wall_seconds: float
    stopped_early: str | None = None  # why a decided rollout stopped before its last frame (run's stop_below_rise_m)


@dataclass
class ArticulationObservation:
    """What one rollout with an articulated object did, task-agnostic.

    ``joint_values``: the interactable joint's value [rad or m] at the start (after the reset,
    before the first step), then at the end of every control frame run (``frames_run + 1``
    values). ``touched_links`` / ``final_contact_links``: hand links (sorted) with a contact
    point within ``touch_distance_m`` of the *moving* (interactable) link at any physics step / at
    the last one; ``touched_other_links``: hand links that touched any other link of the object
    (the carcass, a box body) at any step. ``start_penetration_m``: deepest overlap of the hand
    with any object link or the table at the first step. ``max_link_speed_m_s``: the largest
    linear speed of an object link seen at a control frame. ``unstable`` and early stops as in
    :class:`RolloutObservation`. The interactable joint's metadata is copied from
    ``articulation.json`` so that the verdict needs nothing else.
    """

    object_name: str
    moving_link: str
    joint_name: str
    joint_type: str  # "revolute" (rad) or "prismatic" (m)
    opening_sign: int
    closed: float
    open_target: float
    lower: float
    upper: float
    joint_values: np.ndarray  # (frames_run + 1,)
    key_frame_joint_value: float | None
    start_penetration_m: float
    start_penetrating_links: list[str]
    touched_links: list[str]
    final_contact_links: list[str]
    touched_other_links: list[str]
    max_link_speed_m_s: float
    unstable: str | None
    frames_run: int
    steps_run: int
    sim_seconds: float
    wall_seconds: float

    @property
    def start_joint_value(self) -> float:
        return float(self.joint_values[0])

    @property
    def final_joint_value(self) -> float:
        return float(self.joint_values[-1])


_REACH_MARGIN_M = 0.02  # hand root tracking lag and motion between control frames, early-stop reach bound
_DECIDE_SLACK_M = 0.02  # clearance of every early-stop height comparison


def _shape_extent(shape) -> float:
    """The farthest point [m] of a collision shape from its link's origin (inf for a shape type
    this does not know)."""
    pose = shape.local_pose
    t = np.asarray(pose.p, np.float64)
    physx = sapien.physx
    if isinstance(shape, physx.PhysxCollisionShapeSphere):
        return float(np.linalg.norm(t) + shape.radius)
    if isinstance(shape, (physx.PhysxCollisionShapeCapsule, physx.PhysxCollisionShapeCylinder)):
        return float(np.linalg.norm(t) + shape.half_length + shape.radius)
    if isinstance(shape, physx.PhysxCollisionShapeBox):
        return float(np.linalg.norm(t) + np.linalg.norm(np.asarray(shape.half_size, np.float64)))
    if isinstance(shape, (physx.PhysxCollisionShapeConvexMesh, physx.PhysxCollisionShapeTriangleMesh)):
        verts = np.asarray(shape.get_vertices(), np.float64) * np.asarray(shape.get_scale(), np.float64)
        rot = pose.to_transformation_matrix()[:3, :3]
        return float(np.linalg.norm(verts @ rot.T + t, axis=1).max()) if len(verts) else float(np.linalg.norm(t))
    return float("inf")


# -- parsed-URDF cache ----------------------------------------------------------------------------
_CACHE_SIZE = 32  # parsed files kept per process (a hand is ~30 link builders, an object a few)
_builders: dict[tuple, Any] = {}
_hand_models: dict[tuple, tuple] = {}
_parts: dict[tuple, list] = {}


def _file_key(path: Path) -> tuple:
    """A file's identity for the caches: resolved path, modification time and size."""
    st = path.stat()
    return str(path.resolve()), st.st_mtime_ns, st.st_size


def _remember(cache: dict, key: tuple, value):
    if len(cache) >= _CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def _build_urdf(scene: sapien.Scene, urdf: Path, fix_root_link: bool, material: tuple[float, float, float] | None):
    """Build ``urdf`` into ``scene`` as SAPIEN's ``URDFLoader.load`` does (one articulation), from
    an articulation builder parsed once per file version, root fixing and material.

    Parsing (SAPIEN's Python URDF reader) is most of a load (7.5 of 8.8 ms for the Shadow hand);
    a builder builds the same entities, shapes and joints into any scene, so the scene is as
    fresh as one from a new loader (the A/B of docs/simulate.md: field-for-field identical
    rollouts). Returns the ``PhysxArticulation``, or None when the file has no articulation."""
    key = (_file_key(urdf), bool(fix_root_link), None if material is None else tuple(map(float, material)))
    builder = _builders.get(key)
    if builder is None:
        loader = scene.create_urdf_loader()
        loader.fix_root_link = bool(fix_root_link)
        if material is not None:
            loader.set_material(*material)
        articulations, actors, _cameras = loader.parse(str(urdf))
        if len(articulations) > 1 or actors:
            raise Exception("URDF contains multiple objects, call load_multiple instead")  # as URDFLoader.load
        if not articulations:
            return None
        builder = _remember(_builders, key, articulations[0])
    builder.set_scene(scene)
    try:
        return builder.build()
    finally:
        builder.scene = None  # the cache does not keep the scene alive


class _CachingUrdfScene:
    """The scene as :func:`dexdata.assets.articulated.load_articulated` sees it: its
    ``create_urdf_loader()`` gives a loader whose ``load`` uses :func:`_build_urdf`; everything
    else is the scene's."""

    def __init__(self, scene: sapien.Scene):
        self._scene = scene

    def create_urdf_loader(self) -> "_CachingUrdfLoader":
        return _CachingUrdfLoader(self._scene)

    def __getattr__(self, name):
        return getattr(self._scene, name)


class _CachingUrdfLoader:
    """The part of ``sapien.URDFLoader`` that ``load_articulated`` uses: ``fix_root_link``,
    ``set_material`` and ``load`` (one articulation)."""

    def __init__(self, scene: sapien.Scene):
        self.scene = scene
        self.fix_root_link = True  # URDFLoader's defaults
        self.material: tuple[float, float, float] | None = None

    def set_material(self, static_friction: float, dynamic_friction: float, restitution: float) -> None:
        self.material = (float(static_friction), float(dynamic_friction), float(restitution))

    def load(self, urdf_file: str):
        return _build_urdf(self.scene, Path(urdf_file), self.fix_root_link, self.material)


def _convex_parts(coacd_dir: Path) -> list[np.ndarray]:
    """``dexdata.assets.steps.load_convex_parts`` of a folder, read once per version of its part files."""
    from dexdata.assets.steps import load_convex_parts

    files = sorted(coacd_dir.glob("part_*.obj"))
    key = tuple(_file_key(f) for f in files)
    parts = _parts.get(key) if files else None
    if parts is None:
        parts = load_convex_parts(coacd_dir)
        if files:
            _remember(_parts, key, parts)
    return list(parts)


def _hand_model(model_dir: Path, urdf: Path):
    """(spec, model, float64 kinematics) of a hand_model folder, loaded once per file version."""
    from dexdata.hands.build import MODEL_JSON, load_model_dir
    from dexdata.hands.kinematics import HandKinematics

    key = (_file_key(model_dir / MODEL_JSON), _file_key(urdf))
    cached = _hand_models.get(key)
    if cached is None:
        spec, model, _ = load_model_dir(model_dir)
        cached = _remember(_hand_models, key, (spec, model, HandKinematics(model, dtype=torch.float64)))
    return cached


class TrajectorySimulator:
    """A floating hand, a table and one object, in a fresh CPU scene for every rollout.

    Args:
        model_dir: the hand's ``hand_model`` step folder (``sim_floating.urdf``, ``model.json``).
        params: rollout constants. sim: simulator parameters (timestep, solver iterations).

    Rollouts do not depend on each other (same inputs, same result, whatever ran before): every
    rollout runs in a new PhysX scene (table, hand, object; about 1 ms: the hand's meshes stay in
    SAPIEN's cache and its URDF is parsed once per process and file version, :func:`_build_urdf`),
    while the kinematics and the joint mapping are made once per instance. A used scene is not
    reset instead, because PhysX keeps state that teleporting bodies does not clear (contact pairs
    are re-created in an order that depends on the earlier rollouts): the same lift after another
    rollout in the same scene ended up to 3.4 mm away. The object is a rigid :class:`SimObject` or an
    :class:`ArticulatedSimObject` (:meth:`run` returns the matching observation).
    """

    def __init__(self, model_dir: str | Path, params: RolloutParams | None = None, sim: SimParams | None = None):
        from dexdata.hands.build import SIM_FLOATING_URDF

        self.params = params or RolloutParams()
        self.sim = sim or SimParams()
        model_dir = Path(model_dir)
        self.urdf = model_dir / SIM_FLOATING_URDF
        if not self.urdf.is_file():
            raise FileNotFoundError(f"{self.urdf}: the floating hand's simulation URDF is missing "
                                    f"(build the hand_model step first)")
        self.steps_per_frame = self._steps_per_frame()
        self.spec, self.model, self.kin = _hand_model(model_dir, self.urdf)
        p = self.params
        self.material = sapien.physx.PhysxMaterial(p.friction, p.friction, 0.0)
        self._sapien_to_full: np.ndarray | None = None
        self._base_pose = np.eye(4)  # the floating base's pose for the next rollout
        self._build_scene()
        self.hand_reach_m = self._hand_reach()
        self.finger_of = self._finger_chains()
        self.finger_links = set(self.finger_of)  # the links of dexdata.hands.build.finger_links

    # -- setup ----------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        """A new scene with the table and the hand (no object)."""
        from dexdata.hands.sim_urdf import FLOATING_JOINT_NAMES

        p = self.params
        self.scene = make_scene(self.sim)
        self.table = add_table(self.scene, self.material)
        self.robot = _build_urdf(self.scene, self.urdf, True, (p.friction, p.friction, 0.0))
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

    def _finger_chains(self) -> dict[str, str]:
        """Finger link -> the fingertip that ends its chain (the finger's name): every link on a
        chain from the palm to a fingertip, the palm left out."""
        parent = {j.child: j.parent for j in self.model.joints}
        out: dict[str, str] = {}
        for tip in self.spec.fingertips:
            link = tip
            while link != self.spec.palm_link and link in parent:
                out.setdefault(link, tip)
                link = parent[link]
        return out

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
        from dexdata.assets.articulated import load_articulated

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
                bound = max(bound, reach[link.name] + _shape_extent(shape))
        return bound

    def _lift_decided(self, f: int, frames: int, com0_z: float, rise_m: float, root_z_later: float,
                      object_radius_m: float) -> str | None:
        """Why the rest of a rigid-object rollout cannot change its verdict after frame ``f``, or
        None. All of:

        * the hand cannot touch the object again: its lowest point, bounded by the root's height
          (now, and the lowest root target of the frames left, ``root_z_later``) minus
          :attr:`hand_reach_m` and ``_REACH_MARGIN_M`` (tracking lag, motion between targets), stays
          above the highest the object's top can get: the centre of mass with all its kinetic
          energy turned into height, plus the object's radius about it (``object_radius_m``);
        * that centre-of-mass height is below ``com0_z + rise_m`` (the caller's verdict needs the
          object that high at the end; with no hand, only gravity and the table act on it);
        * the object cannot become unstable: with all of its energy above the table top as speed
          it stays below ``max_object_speed_m_s``, and it cannot leave the table early enough to
          fall to that speed before the end (straight down from its bound speed, ``t_fall``).

        ``_DECIDE_SLACK_M`` keeps every comparison clear of the solver's small energy errors
        (penetration recovery). Then the last step has no touch, no later step can have one, the
        centre of mass ends below the needed rise and the object's state stays finite (and so does
        the hand's, driven in free space): the verdict of the full rollout is the verdict now."""
        g = float(np.linalg.norm(self.scene.physx_system.config.gravity))
        hand_low = min(float(self._root_link.entity_pose.p[2]), root_z_later) - self.hand_reach_m - _REACH_MARGIN_M
        body = self.object
        pose = body.entity_pose * body.cmass_local_pose
        com = np.asarray(pose.p, np.float64)
        v = np.asarray(body.linear_velocity, np.float64)
        w_body = pose.to_transformation_matrix()[:3, :3].T @ np.asarray(body.angular_velocity, np.float64)
        inertia = np.asarray(body.inertia, np.float64)  # principal moments, cmass frame
        ke_per_kg = 0.5 * float(v @ v) + 0.5 * float(inertia @ (w_body * w_body)) / body.mass
        if not (np.all(np.isfinite(com)) and np.isfinite(ke_per_kg) and g > 0):
            return None
        com_max_z = com[2] + ke_per_kg / g
        if com_max_z + _DECIDE_SLACK_M >= com0_z + rise_m:
            return None
        if hand_low <= com_max_z + object_radius_m + _DECIDE_SLACK_M:
            return None
        v2 = 2.0 * ke_per_kg + 2.0 * g * max(com[2], 0.0)  # speed squared with every joule above z = 0
        v_max = self.params.max_object_speed_m_s
        if v2 >= v_max * v_max:
            return None
        t_left = (frames - 1 - f) * self.steps_per_frame * self.sim.timestep_s
        t_fall = (v_max - math.sqrt(v2)) / g  # the shortest fall off the table that reaches v_max
        if t_left >= t_fall and np.any(np.abs(com[:2]) + object_radius_m + np.sqrt(v2) * t_left >= self._table_half_xy):
            return None
        return (f"decided: the object cannot rise {rise_m:g} m and the hand cannot reach it "
                f"(frames {f + 1}-{frames - 1} not run)")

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
        targets = np.asarray(targets, np.float64)
        if targets.ndim != 2 or targets.shape[1] != ROOT_DOF + self.num_actuated or not len(targets):
            raise ValueError(f"targets must be (F >= 1, {ROOT_DOF + self.num_actuated}), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            raise ValueError("targets contain non-finite values")
        return targets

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
        self._base_pose = _base_pose(base_pose_world)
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
            check = root_z_later - self.hand_reach_m - _REACH_MARGIN_M > 0.0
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
        self._base_pose = _base_pose(base_pose_world)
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


# -- lift task ----------------------------------------------------------------------------------
def hold_frames(params: "LiftParams | ArticulationParams", control_hz: float) -> int:
    """Control frames the last frame is repeated for (``hold_time_s``, rounded up)."""
    return int(np.ceil(params.hold_time_s * control_hz - 1e-9))


def lift_targets(frames: np.ndarray, params: LiftParams, control_hz: float) -> np.ndarray:
    """(T + H, 6 + A): the trajectory's frames, then the last one held for ``hold_time_s``."""
    frames = np.asarray(frames, np.float64)
    hold = np.repeat(frames[-1:], hold_frames(params, control_hz), axis=0)
    return np.concatenate([frames, hold], axis=0)


def count_fingers(links: Iterable[str], finger_of: Mapping[str, str], by: str) -> list[str]:
    """Distinct fingers among hand links (sorted): finger links (``by="link"``) or the fingertips
    ending their chains (``by="chain"``); palm and other non-finger links are left out."""
    fingers = [n for n in links if n in finger_of]
    return sorted(set(fingers) if by == "link" else {finger_of[n] for n in fingers})


def lift_verdict(obs: RolloutObservation, params: LiftParams, finger_of: Mapping[str, str]) -> tuple[bool, str]:
    """(success, failure reason) of a lift rollout; reasons in :data:`FAILURE_REASONS`, checked in
    this order: penetration_at_start, unstable, never_touched (no finger link ever touched the
    object), dropped (the centre of mass ended less than ``lift_height_m - lift_tolerance_m`` above
    its start), few_fingers (lifted, but fewer than ``min_contact_fingers`` fingers touch it at the
    end), else ok."""
    if obs.start_penetrating_links:
        return False, "penetration_at_start"
    if obs.unstable is not None:
        return False, "unstable"
    if not count_fingers(obs.touched_links, finger_of, "link"):
        return False, "never_touched"
    lift = float(obs.final_com_world_m[2] - obs.start_com_world_m[2])
    if lift < params.lift_height_m - params.lift_tolerance_m:
        return False, "dropped"
    if len(count_fingers(obs.final_contact_links, finger_of, params.count_fingers_by)) < params.min_contact_fingers:
        return False, "few_fingers"
    return True, "ok"


@dataclass(frozen=True)
class LiftResult:
    """The label of one lift trajectory (positions in the world frame)."""

    success: bool
    failure_reason: str
    lift_height_m: float  # centre of mass, end minus start
    final_object_pos_world_m: np.ndarray  # (3,) object frame origin
    final_object_quat_wxyz: np.ndarray  # (4,)
    contact_fingers: list[str]  # distinct fingers touching the object in the final step (count_fingers_by)
    num_contact_fingers: int
    contact_links: list[str]  # every hand link touching it in the final step (palm included)
    touched_fingers: list[str]  # finger links that touched it at any step
    start_penetration_m: float
    key_frame_object_shift_m: float  # centre of mass displacement at the key frame (NaN if not reached)
    max_object_speed_m_s: float
    num_frames: int  # trajectory frames (without the hold)
    key_frame: int
    sim_seconds: float
    wall_seconds: float
    detail: str = ""


def lift_result(obs: RolloutObservation, traj: Trajectory, params: LiftParams,
                finger_of: Mapping[str, str]) -> LiftResult:
    """Combine an observation and the lift verdict into a :class:`LiftResult`."""
    success, reason = lift_verdict(obs, params, finger_of)
    fingers = count_fingers(obs.final_contact_links, finger_of, params.count_fingers_by)
    shift = (float(np.linalg.norm(obs.key_frame_com_world_m - obs.start_com_world_m))
             if obs.key_frame_com_world_m is not None else float("nan"))
    if reason == "penetration_at_start":
        detail = f"{obs.start_penetration_m * 1e3:.1f} mm, links {obs.start_penetrating_links}"
    else:
        detail = obs.unstable or obs.stopped_early or ""
    return LiftResult(
        success=success, failure_reason=reason,
        lift_height_m=float(obs.final_com_world_m[2] - obs.start_com_world_m[2]),
        final_object_pos_world_m=obs.final_object_pos_world_m, final_object_quat_wxyz=obs.final_object_quat_wxyz,
        contact_fingers=fingers, num_contact_fingers=len(fingers), contact_links=list(obs.final_contact_links),
        touched_fingers=count_fingers(obs.touched_links, finger_of, "link"),
        start_penetration_m=obs.start_penetration_m, key_frame_object_shift_m=shift,
        max_object_speed_m_s=obs.max_object_speed_m_s, num_frames=int(len(traj.frames)),
        key_frame=int(traj.key_frame), sim_seconds=obs.sim_seconds, wall_seconds=obs.wall_seconds, detail=detail,
    )


def rollout_lift(simulator: TrajectorySimulator, trajectory: Trajectory | Mapping[str, Any], obj: SimObject,
                 params: LiftParams | None = None, label: str = "trajectory") -> LiftResult:
    """Simulate one lift trajectory on an existing simulator and label it."""
    params = params or LiftParams()
    traj = Trajectory.coerce(trajectory)
    frames = check_trajectory(traj, simulator.num_actuated, simulator.spec.name, label)
    targets = lift_targets(frames, params, simulator.params.control_hz)
    rise = params.lift_height_m - params.lift_tolerance_m if simulator.params.stop_when_decided else None
    obs = simulator.run(targets, obj, key_frame=int(traj.key_frame), base_pose_world=traj.base_pose_world,
                        stop_below_rise_m=rise)
    return lift_result(obs, traj, params, simulator.finger_of)


def simulate_lift(hand_model_dir: str | Path, trajectories: Sequence[Trajectory | Mapping[str, Any]],
                  objects: SimObject | Sequence[SimObject], params: LiftParams | None = None,
                  rollout: RolloutParams | None = None, sim: SimParams | None = None) -> list[LiftResult]:
    """Label lift trajectories of one hand: one scene, one rollout per trajectory (in order).

    ``objects``: one :class:`SimObject` per trajectory, or a single one shared by all. Every
    trajectory is checked before any simulation, so bad input fails fast (ValueError naming the
    trajectory's index and the problem).
    """
    params = params or LiftParams()
    objs = [objects] * len(trajectories) if isinstance(objects, SimObject) else list(objects)
    if len(objs) != len(trajectories):
        raise ValueError(f"{len(trajectories)} trajectories but {len(objs)} objects (give one per trajectory, "
                         f"or a single SimObject)")
    simulator = TrajectorySimulator(hand_model_dir, rollout, sim)
    trajs = [Trajectory.coerce(t) for t in trajectories]
    for i, (t, o) in enumerate(zip(trajs, objs)):
        check_trajectory(t, simulator.num_actuated, simulator.spec.name, f"trajectory {i}")
        check_object(o)
    return [rollout_lift(simulator, t, o, params, f"trajectory {i}") for i, (t, o) in enumerate(zip(trajs, objs))]


# -- table ----------------------------------------------------------------------------------------
def _field(name, type_, unit, doc):
    """A non-null result column with its unit and description in the field metadata."""
    import pyarrow as pa

    return pa.field(name, type_, nullable=False, metadata={"unit": unit, "doc": doc})


def _results_to_table(results, schema):
    """One row per result: ``trajectory_index`` then every other column read from the result's
    attribute of that name (numpy arrays become lists)."""
    import pyarrow as pa

    cols: dict[str, list] = {name: [] for name in schema.names}
    for i, r in enumerate(results):
        cols["trajectory_index"].append(i)
        for name in schema.names[1:]:
            value = getattr(r, name)
            cols[name].append([float(v) for v in value] if isinstance(value, np.ndarray) else value)
    return pa.Table.from_pydict(cols, schema=schema)


def lift_results_schema():
    """The pyarrow schema of :func:`results_table` (units in the names and in the field metadata)."""
    import pyarrow as pa

    f = _field

    return pa.schema([
        f("trajectory_index", pa.int32(), "", "position of the trajectory in the input list"),
        f("success", pa.bool_(), "", "lifted enough with enough fingers (failure_reason == 'ok')"),
        f("failure_reason", pa.string(), "", "one of " + ", ".join(FAILURE_REASONS)),
        f("lift_height_m", pa.float64(), "m", "object centre of mass height at the end minus at the start"),
        f("final_object_pos_world_m", pa.list_(pa.float64(), 3), "m", "object frame origin at the end, world"),
        f("final_object_quat_wxyz", pa.list_(pa.float64(), 4), "", "object orientation at the end, world"),
        f("contact_fingers", pa.list_(pa.string()), "", "distinct fingers touching the object in the final step"),
        f("num_contact_fingers", pa.int32(), "", "len(contact_fingers)"),
        f("contact_links", pa.list_(pa.string()), "", "every hand link touching the object in the final step"),
        f("touched_fingers", pa.list_(pa.string()), "", "finger links that touched the object at any step"),
        f("start_penetration_m", pa.float64(), "m", "deepest hand-object/table overlap at the first step"),
        f("key_frame_object_shift_m", pa.float64(), "m", "object centre of mass displacement at the key frame"),
        f("max_object_speed_m_s", pa.float64(), "m/s", "largest object speed seen at a control frame"),
        f("num_frames", pa.int32(), "", "trajectory control frames (without the hold)"),
        f("key_frame", pa.int32(), "", "the trajectory's key frame"),
        f("sim_seconds", pa.float64(), "s", "simulated time (stops early on penetration or instability)"),
        f("wall_seconds", pa.float64(), "s", "wall time of the rollout"),
        f("detail", pa.string(), "", "penetrating links or the instability, else empty"),
    ], metadata={"dexdata.schema": "lift_results", "dexdata.schema_version": "1.0"})


def results_table(results: Sequence[LiftResult]):
    """A pyarrow Table of lift results, one row per result (schema :func:`lift_results_schema`)."""
    return _results_to_table(results, lift_results_schema())


# -- articulation task --------------------------------------------------------------------------
def articulation_targets(frames: np.ndarray, params: ArticulationParams, control_hz: float) -> np.ndarray:
    """(T + H, 6 + A): the trajectory's frames, then the last one held for ``hold_time_s``."""
    frames = np.asarray(frames, np.float64)
    hold = np.repeat(frames[-1:], hold_frames(params, control_hz), axis=0)
    return np.concatenate([frames, hold], axis=0)


def required_opening(joint_type: str, closed: float, open_target: float, lower: float, upper: float,
                     opening_sign: int, params: ArticulationParams) -> float:
    """The opening [rad or m] the verdict asks for (see :class:`ArticulationParams`): revolute
    ``min(open_rad, room)`` with ``room`` the range from ``closed`` to the limit on the opening
    side; prismatic ``min(open_m, |open_target - closed|)``."""
    if joint_type == "revolute":
        room = (upper - closed) if opening_sign > 0 else (closed - lower)
        return float(min(params.open_rad, room))
    if joint_type == "prismatic":
        return float(min(params.open_m, abs(open_target - closed)))
    raise ValueError(f"interactable joint type {joint_type!r} is not 'revolute' or 'prismatic'")


def _required(obs: ArticulationObservation, params: ArticulationParams) -> float:
    return required_opening(obs.joint_type, obs.closed, obs.open_target, obs.lower, obs.upper, obs.opening_sign,
                            params)


def opening_of(obs: ArticulationObservation) -> tuple[float, float]:
    """(opening at the end, largest opening seen) [rad or m]: the joint value minus its start
    value, times the opening sign (positive: more open)."""
    signed = obs.opening_sign * (np.asarray(obs.joint_values, np.float64) - obs.joint_values[0])
    return float(signed[-1]), float(np.max(signed))


def articulation_verdict(obs: ArticulationObservation, params: ArticulationParams,
                         finger_of: Mapping[str, str]) -> tuple[bool, str]:
    """(success, failure reason) of an articulation rollout; reasons in
    :data:`ARTICULATION_FAILURE_REASONS`, checked in this order: penetration_at_start, unstable,
    never_touched (no finger link ever touched the moving link), not_opened (the opening at the
    end of the hold is less than :func:`required_opening`), few_fingers (opened, but fewer than
    ``min_contact_fingers`` fingers touch the moving link in the final step), else ok."""
    if obs.start_penetrating_links:
        return False, "penetration_at_start"
    if obs.unstable is not None:
        return False, "unstable"
    if not count_fingers(obs.touched_links, finger_of, "link"):
        return False, "never_touched"
    opening, _ = opening_of(obs)
    if not opening >= _required(obs, params):
        return False, "not_opened"
    if len(count_fingers(obs.final_contact_links, finger_of, params.count_fingers_by)) < params.min_contact_fingers:
        return False, "few_fingers"
    return True, "ok"


@dataclass(frozen=True)
class ArticulationResult:
    """The label of one articulation trajectory (joint values in rad for a revolute joint, m for a
    prismatic one: ``joint_unit``)."""

    success: bool
    failure_reason: str
    object_name: str
    moving_link: str
    joint_name: str
    joint_type: str  # "revolute" or "prismatic"
    joint_unit: str  # "rad" or "m"
    opening: float  # (end - start) * opening_sign
    opening_max: float  # the largest opening seen at a control frame
    required_opening: float
    start_joint_value: float
    final_joint_value: float
    key_frame_opening: float  # opening at the end of the key frame (NaN if not reached)
    joint_values: np.ndarray  # at the start and after every control frame run
    contact_fingers: list[str]  # distinct fingers touching the moving link in the final step
    num_contact_fingers: int
    contact_links: list[str]  # every hand link touching the moving link in the final step (palm included)
    touched_fingers: list[str]  # finger links that touched the moving link at any step
    touched_other_links: list[str]  # hand links that touched another object link at any step
    start_penetration_m: float
    max_link_speed_m_s: float
    num_frames: int  # trajectory frames (without the hold)
    key_frame: int
    sim_seconds: float
    wall_seconds: float
    detail: str = ""


def articulation_result(obs: ArticulationObservation, traj: Trajectory, params: ArticulationParams,
                        finger_of: Mapping[str, str]) -> ArticulationResult:
    """Combine an observation and the articulation verdict into an :class:`ArticulationResult`."""
    success, reason = articulation_verdict(obs, params, finger_of)
    fingers = count_fingers(obs.final_contact_links, finger_of, params.count_fingers_by)
    opening, opening_max = opening_of(obs)
    key_opening = (float(obs.opening_sign * (obs.key_frame_joint_value - obs.start_joint_value))
                   if obs.key_frame_joint_value is not None else float("nan"))
    if reason == "penetration_at_start":
        detail = f"{obs.start_penetration_m * 1e3:.1f} mm, links {obs.start_penetrating_links}"
    else:
        detail = obs.unstable or ""
    return ArticulationResult(
        success=success, failure_reason=reason, object_name=obs.object_name, moving_link=obs.moving_link,
        joint_name=obs.joint_name, joint_type=obs.joint_type,
        joint_unit="rad" if obs.joint_type == "revolute" else "m", opening=opening, opening_max=opening_max,
        required_opening=_required(obs, params), start_joint_value=obs.start_joint_value,
        final_joint_value=obs.final_joint_value, key_frame_opening=key_opening,
        joint_values=np.asarray(obs.joint_values, np.float64), contact_fingers=fingers,
        num_contact_fingers=len(fingers), contact_links=list(obs.final_contact_links),
        touched_fingers=count_fingers(obs.touched_links, finger_of, "link"),
        touched_other_links=list(obs.touched_other_links), start_penetration_m=obs.start_penetration_m,
        max_link_speed_m_s=obs.max_link_speed_m_s, num_frames=int(len(traj.frames)), key_frame=int(traj.key_frame),
        sim_seconds=obs.sim_seconds, wall_seconds=obs.wall_seconds, detail=detail,
    )


def rollout_articulation(simulator: TrajectorySimulator, trajectory: Trajectory | Mapping[str, Any],
                         obj: ArticulatedSimObject, params: ArticulationParams | None = None,
                         label: str = "trajectory") -> ArticulationResult:
    """Simulate one articulation trajectory on an existing simulator and label it."""
    params = params or ArticulationParams()
    traj = Trajectory.coerce(trajectory)
    frames = check_trajectory(traj, simulator.num_actuated, simulator.spec.name, label)
    targets = articulation_targets(frames, params, simulator.params.control_hz)
    obs = simulator.run_articulated(targets, obj, key_frame=int(traj.key_frame), base_pose_world=traj.base_pose_world)
    return articulation_result(obs, traj, params, simulator.finger_of)


def simulate_articulation(hand_model_dir: str | Path, trajectories: Sequence[Trajectory | Mapping[str, Any]],
                          objects: ArticulatedSimObject | Sequence[ArticulatedSimObject],
                          params: ArticulationParams | None = None, rollout: RolloutParams | None = None,
                          sim: SimParams | None = None) -> list[ArticulationResult]:
    """Label articulation trajectories of one hand: one rollout per trajectory (in order), each in
    a fresh scene.

    ``objects``: one :class:`ArticulatedSimObject` per trajectory, or a single one shared by all.
    Every trajectory and object is checked before any simulation, so bad input fails fast
    (ValueError naming the trajectory's index and the problem; FileNotFoundError naming a missing
    object folder or file).
    """
    params = params or ArticulationParams()
    objs = [objects] * len(trajectories) if isinstance(objects, ArticulatedSimObject) else list(objects)
    if len(objs) != len(trajectories):
        raise ValueError(f"{len(trajectories)} trajectories but {len(objs)} objects (give one per trajectory, "
                         f"or a single ArticulatedSimObject)")
    simulator = TrajectorySimulator(hand_model_dir, rollout, sim)
    trajs = [Trajectory.coerce(t) for t in trajectories]
    for i, (t, o) in enumerate(zip(trajs, objs)):
        check_trajectory(t, simulator.num_actuated, simulator.spec.name, f"trajectory {i}")
        check_articulated_object(o)
    return [rollout_articulation(simulator, t, o, params, f"trajectory {i}")
            for i, (t, o) in enumerate(zip(trajs, objs))]


def articulation_results_schema():
    """The pyarrow schema of :func:`articulation_results_table` (units in the names and in the field
    metadata; joint quantities are in ``joint_unit``: rad for a revolute joint, m for a prismatic one)."""
    import pyarrow as pa

    f = _field

    joint = "rad or m (joint_unit)"
    return pa.schema([
        f("trajectory_index", pa.int32(), "", "position of the trajectory in the input list"),
        f("success", pa.bool_(), "", "opened enough with enough fingers on the moving link (failure_reason == 'ok')"),
        f("failure_reason", pa.string(), "", "one of " + ", ".join(ARTICULATION_FAILURE_REASONS)),
        f("object_name", pa.string(), "", "the articulated object's name (default: its folder's name)"),
        f("moving_link", pa.string(), "", "the interactable (moving) link"),
        f("joint_name", pa.string(), "", "the interactable joint"),
        f("joint_type", pa.string(), "", "revolute or prismatic"),
        f("joint_unit", pa.string(), "", "rad (revolute) or m (prismatic): the unit of the joint columns"),
        f("opening", pa.float64(), joint, "joint value at the end minus at the start, times the opening sign"),
        f("opening_max", pa.float64(), joint, "largest opening seen at a control frame"),
        f("required_opening", pa.float64(), joint, "the opening success needs (required_opening)"),
        f("start_joint_value", pa.float64(), joint, "interactable joint value at the start"),
        f("final_joint_value", pa.float64(), joint, "interactable joint value at the end of the hold"),
        f("key_frame_opening", pa.float64(), joint, "opening at the end of the key frame (NaN if not reached)"),
        f("joint_values", pa.list_(pa.float64()), joint, "joint value at the start and after every control frame run"),
        f("contact_fingers", pa.list_(pa.string()), "", "distinct fingers touching the moving link in the final step"),
        f("num_contact_fingers", pa.int32(), "", "len(contact_fingers)"),
        f("contact_links", pa.list_(pa.string()), "", "every hand link touching the moving link in the final step"),
        f("touched_fingers", pa.list_(pa.string()), "", "finger links that touched the moving link at any step"),
        f("touched_other_links", pa.list_(pa.string()), "", "hand links that touched another object link at any step"),
        f("start_penetration_m", pa.float64(), "m", "deepest hand-object/table overlap at the first step"),
        f("max_link_speed_m_s", pa.float64(), "m/s", "largest object link speed seen at a control frame"),
        f("num_frames", pa.int32(), "", "trajectory control frames (without the hold)"),
        f("key_frame", pa.int32(), "", "the trajectory's key frame"),
        f("sim_seconds", pa.float64(), "s", "simulated time (stops early on penetration or instability)"),
        f("wall_seconds", pa.float64(), "s", "wall time of the rollout"),
        f("detail", pa.string(), "", "penetrating links or the instability, else empty"),
    ], metadata={"dexdata.schema": "articulation_results", "dexdata.schema_version": "1.0"})


def articulation_results_table(results: Sequence[ArticulationResult]):
    """A pyarrow Table of articulation results, one row per result (schema
    :func:`articulation_results_schema`)."""
    return _results_to_table(results, articulation_results_schema())
