"""Backend-neutral parameters of the physics tasks (no engine import).

Every backend reads the same dataclasses, so a configuration means the same experiment on any
engine: :class:`SimParams` (timestep, solver iterations, contact offset: the Dex1B appendix
table), :class:`RolloutParams` (the trajectory rollout core: drives, friction, mass, touch and
stability thresholds), the task verdicts :class:`LiftParams` and :class:`ArticulationParams`,
the 6-direction grasp test :class:`SimTestParams` and the stable-pose check :class:`StableParams`.
Each has ``from_config(dict)``, reading the keys that name its fields.
"""

from __future__ import annotations

from dataclasses import dataclass

from dexdata.params import from_config


@dataclass(frozen=True)
class SimParams:
    """Simulator parameters (defaults: the Dex1B appendix table)."""

    timestep_s: float = 0.01
    solver_position_iterations: int = 30
    solver_velocity_iterations: int = 1
    contact_offset_m: float = 0.001

    @classmethod
    def from_config(cls, cfg: dict) -> "SimParams":
        return from_config(cls, cfg)


@dataclass(frozen=True)
class SimTestParams:
    """Constants of the 6-direction grasp test (see :mod:`dexdata.physics.sapien.grasp_test` for
    why each value)."""

    friction: float = 1.0  # static = dynamic, hand and object
    object_mass_kg: float = 0.1
    stiffness: float = 5.0  # N m / rad (N / m for prismatic joints)
    damping: float = 0.1  # N m s / rad
    force_limit: float = 50.0  # N m per joint drive
    squeeze_rad: float = 0.1  # revolute joints, along the closing direction
    squeeze_m: float = 0.005  # prismatic joints
    settle_time_s: float = 0.3
    test_time_s: float = 1.0
    acceleration_m_s2: float = 9.8
    max_translation_m: float = 0.02

    @classmethod
    def from_config(cls, cfg: dict) -> "SimTestParams":
        return from_config(cls, cfg)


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
    ``opening_sign``. Required (:func:`dexdata.physics.tasks.required_opening`): revolute
    ``open_rad``, or the room from the closed value to the joint limit when that is smaller;
    prismatic ``open_m``, or the object's ``open_target - closed`` when that is smaller (a drawer
    with a short travel: 80% of it). ``min_contact_fingers`` / ``count_fingers_by`` as
    :class:`LiftParams`, counted on the moving link's contacts in the final physics step. The last
    frame is held ``hold_time_s`` before judging, so that a lid that is not held falls back.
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


@dataclass(frozen=True)
class StableParams:
    """The stable-pose check: candidates (``max_poses`` most probable, each at least
    ``min_probability``) dropped from ``table_margin_m`` above the table and simulated for
    ``settle_time_s``; stable when the centre of mass moved less than ``max_translation_m`` and the
    object turned less than ``max_rotation_deg`` (mass and friction of the object and table)."""

    max_poses: int = 4
    min_probability: float = 0.02
    table_margin_m: float = 0.0005
    settle_time_s: float = 1.0
    max_translation_m: float = 0.01
    max_rotation_deg: float = 5.0
    object_mass_kg: float = 0.1
    static_friction: float = 0.5
    dynamic_friction: float = 0.5

    @classmethod
    def from_config(cls, cfg: dict) -> "StableParams":
        return from_config(cls, cfg)
