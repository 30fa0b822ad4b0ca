"""Backend-neutral input, observation and result types of the physics tasks (no engine import).

Inputs: :class:`Trajectory` (per-frame drive targets of the floating hand), a rigid
:class:`SimObject` (convex parts and a start pose) or an :class:`ArticulatedSimObject` (a
``dexdata.objects.articulated`` folder and a pose), checked by :func:`check_trajectory`,
:func:`check_object` and :func:`check_articulated_object`. Batch items (what one entry of a
backend call holds, :mod:`dexdata.physics.backend`): :class:`LiftItem`, :class:`ArticulationItem`,
:class:`GraspTestItem`, :class:`SettleItem`. Observations (what a rollout measured, no verdict):
:class:`RolloutObservation`, :class:`ArticulationObservation`, :class:`SettleObservation`.
Results (labels): :class:`LiftResult`, :class:`ArticulationResult`, :class:`SimTestResult`,
:class:`PoseCheck`.

Frames and units: ``_world`` is the world frame (z up, table top at z = 0); ``_obj`` the object
frame; ``_table`` the table frame; lengths in metres, angles in radians, quaternions (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Hashable, Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from dexdata.objects.articulated import read_articulation
from dexdata.physics.cache import convex_parts

ROOT_DOF = 6  # floating root joints: x, y, z [m], rx, ry, rz [rad]
FAILURE_REASONS = ("ok", "penetration_at_start", "never_touched", "dropped", "few_fingers", "unstable")
ARTICULATION_FAILURE_REASONS = ("ok", "penetration_at_start", "never_touched", "not_opened", "few_fingers",
                                "unstable")
GRAVITY_DIRECTIONS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64
)
DIRECTION_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")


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
        parts = convex_parts(Path(coacd_dir))
        if not parts:
            raise FileNotFoundError(f"{coacd_dir}: no part_*.obj convex parts (run the coacd step first)")
        return cls.from_pos_quat([p * float(scale_m) for p in parts], pos_world_m, quat_wxyz_world,
                                 name or f"{Path(coacd_dir).parent.name}@{scale_m:g}")


@dataclass(frozen=True)
class ArticulatedSimObject:
    """An articulated object: a ``dexdata.objects.articulated`` folder (``articulation.json``,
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


def base_pose(base_pose_world) -> np.ndarray:
    """The floating base's pose (4, 4); identity for None; ValueError unless a proper rigid pose."""
    if base_pose_world is None:
        return np.eye(4)
    check_pose("trajectory base", base_pose_world)
    return np.asarray(base_pose_world, np.float64)


def check_pose(what: str, pose_world) -> None:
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
    check_pose(f"object {obj.name!r}", obj.pose_world)


def check_articulated_object(obj: ArticulatedSimObject) -> dict[str, Any]:
    """The object's validated ``articulation.json`` content (its ``interactable`` block names the
    moving link and joint).

    Raises:
        TypeError: not an :class:`ArticulatedSimObject`.
        FileNotFoundError: the folder, its ``articulation.json`` or a file it lists is missing
            (the message names the path).
        ValueError: invalid metadata, pose or start joint value (the message names the object).
    """
    if not isinstance(obj, ArticulatedSimObject):
        raise TypeError(f"an articulated object must be an ArticulatedSimObject, got {type(obj).__name__}")
    folder = Path(obj.folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"articulated object {obj.label!r}: folder {folder} does not exist "
                                f"(write it with dexdata.objects.articulated.write_articulated)")
    meta = read_articulation(folder)
    check_pose(f"articulated object {obj.label!r}", obj.pose_world)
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



# -- batch items --------------------------------------------------------------------------------
@dataclass(frozen=True)
class LiftItem:
    """One rigid-object rollout of a batch: ``targets`` (F, 6 + A) float64 drive targets (one row
    per control frame, row 0 also the initial state, the hold already appended), the object at its
    start pose, the key frame (where ``key_frame_com_world_m`` is read; None: never), the floating
    base's (4, 4) pose (None: the world frame) and ``stop_below_rise_m`` (the rise of the centre of
    mass [m] the verdict needs, for the early stop of a decided lift; None: run every frame)."""

    targets: np.ndarray
    obj: SimObject
    key_frame: int | None = None
    base_pose_world: np.ndarray | None = None
    stop_below_rise_m: float | None = None


@dataclass(frozen=True)
class ArticulationItem:
    """One articulated-object rollout of a batch: ``targets`` as :class:`LiftItem`, the object
    (root fixed at its pose, the interactable joint at its start value), key frame and base pose."""

    targets: np.ndarray
    obj: ArticulatedSimObject
    key_frame: int | None = None
    base_pose_world: np.ndarray | None = None


@dataclass(frozen=True)
class GraspTestItem:
    """One grasp of a 6-direction test batch: the hand root's (4, 4) pose in the world [m], the (A,)
    actuated joint values in ``HandKinematics.actuated_names`` order [rad or m], the object frame's
    (4, 4) pose in the world, the object's convex parts (object frame, m), and ``object_key`` (e.g.
    (object_id, scale)): a name for the object; items with the same key have the same parts, so a
    backend may share their geometry (never simulation state: a result depends on its item only)."""

    root_world: np.ndarray
    q_actuated: np.ndarray
    object_world: np.ndarray
    parts_obj_m: Sequence[np.ndarray]
    object_key: Hashable | None = None


@dataclass(frozen=True)
class SettleItem:
    """One stable-pose candidate: the object's convex parts (object frame, m, at its scale) and the
    (4, 4) object -> table transform that rests it on z = 0."""

    parts_obj_m: Sequence[np.ndarray]
    transform_table: np.ndarray


# -- observations -------------------------------------------------------------------------------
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


@dataclass(frozen=True)
class SettleObservation:
    """A dropped candidate pose after ``settle_time_s``: how far its centre of mass moved [m]
    (the initial drop of ``table_margin_m`` left out) and how far it turned [deg]; inf when the
    state became non-finite."""

    translation_m: float
    rotation_deg: float


# -- results ------------------------------------------------------------------------------------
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
    # (3,) centre of mass at the end minus at the start, world frame (its z: lift_height_m); None: not given
    object_displacement_world_m: np.ndarray | None = None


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


@dataclass
class SimTestResult:
    """One grasp: per direction (order of :data:`DIRECTION_NAMES`) whether it held, and travel."""

    holds: np.ndarray  # (6,) bool
    translation_m: np.ndarray  # (6,) centre-of-mass distance from the grasp pose at the end [m]
    settle_translation_m: float  # how far the squeeze alone moved the object [m]
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def success_all6(self) -> bool:
        return bool(np.all(self.holds))

    @property
    def success_any(self) -> bool:
        return bool(np.any(self.holds))


@dataclass(frozen=True)
class PoseCheck:
    """One candidate resting pose and what the simulation made of it."""

    pose_id: int
    transform_table: np.ndarray  # (4, 4) object frame -> table frame, resting on z = 0
    probability: float
    translation_m: float
    rotation_deg: float
    stable: bool

    @property
    def quat_wxyz(self) -> np.ndarray:
        x, y, z, w = Rotation.from_matrix(self.transform_table[:3, :3]).as_quat()
        q = np.array([w, x, y, z])
        return q if q[0] >= 0 else -q
