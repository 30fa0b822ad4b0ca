"""The physics tasks' pure logic (numpy / torch, no engine import).

What turns a trajectory into a backend's drive targets, and a backend's observation into a label:

* lift: :func:`lift_targets` (the frames, then the last one held for ``hold_time_s``),
  :func:`lift_verdict` (observation -> success and failure reason), :func:`lift_result`;
* articulation: :func:`articulation_targets`, :func:`required_opening`, :func:`opening_of`,
  :func:`articulation_verdict`, :func:`articulation_result`;
* both: :func:`hold_frames`, :func:`count_fingers` and :func:`finger_chains` (finger link -> the
  fingertip ending its chain);
* the grasp test: :func:`squeeze_targets` (joint targets moved along the closing direction);
* stable poses: :func:`rotation_angle_deg`, :func:`pose_is_stable`.
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping, Sequence

import numpy as np
import torch

from dexdata.hands.derived import closing_direction
from dexdata.physics.params import ArticulationParams, LiftParams, SimTestParams, StableParams
from dexdata.physics.types import (
    ROOT_DOF,
    ArticulationObservation,
    ArticulationResult,
    LiftResult,
    RolloutObservation,
    SettleObservation,
    Trajectory,
)


# -- lift ---------------------------------------------------------------------------------------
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
        object_displacement_world_m=np.asarray(obs.final_com_world_m, np.float64)
        - np.asarray(obs.start_com_world_m, np.float64),
    )



# -- articulation -------------------------------------------------------------------------------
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



# -- several engines ------------------------------------------------------------------------------
def combined_success(success_by_engine: Mapping[str, Sequence[bool]], deciding: Sequence[str]) -> list[bool]:
    """Per trajectory: every engine of ``deciding`` (:func:`dexdata.physics.deciding_engines`) says
    success (``success_by_engine``: engine -> one verdict per trajectory, in the same order)."""
    missing = [e for e in deciding if e not in success_by_engine]
    if missing or not deciding:
        raise ValueError(f"deciding engines {list(deciding)}: no verdicts of {missing} "
                         f"(labelled by {sorted(success_by_engine)})")
    counts = {len(v) for v in success_by_engine.values()}
    if len(counts) != 1:
        raise ValueError(f"engines labelled different numbers of trajectories: "
                         f"{ {e: len(v) for e, v in success_by_engine.items()} }")
    return [all(bool(success_by_engine[e][i]) for e in deciding) for i in range(counts.pop())]


# -- grasp test and stable poses -----------------------------------------------------------------
def squeeze_targets(kin, q_actuated: np.ndarray, params: SimTestParams) -> np.ndarray:
    """(A,) actuated drive targets: ``q`` moved along the closing direction, clipped to the limits."""
    q = torch.as_tensor(np.asarray(q_actuated, np.float64), dtype=kin.dtype)
    lo, hi = kin.joint_limits()
    by_name = {j.name: j for j in kin.model.joints}
    amount = torch.tensor([params.squeeze_m if by_name[n].kind == "prismatic" else params.squeeze_rad
                           for n in kin.actuated_names], dtype=kin.dtype)
    target = q + amount * closing_direction(kin).to(kin.dtype)
    return torch.minimum(torch.maximum(target, lo), hi).numpy().astype(np.float64)


# -- the lift rollout's early stop (docs/simulate.md "Rollout"; both backends' state, one rule) ---
REACH_MARGIN_M = 0.02  # hand root tracking lag and motion between control frames, early-stop reach bound
DECIDE_SLACK_M = 0.02  # clearance of every early-stop height comparison


def lift_decided(com: np.ndarray, v: np.ndarray, w_body: np.ndarray, inertia: np.ndarray, mass, g: float,
                 hand_low: float, time_left_s: float, com0_z: float, rise_m: float, object_radius_m: float,
                 table_half_xy: np.ndarray, max_speed: float, f: int, frames: int) -> str | None:
    """Why the rest of a rigid-object lift cannot change its verdict after frame ``f``, or None
    (the rule of ``TrajectorySimulator._lift_decided``): the object's centre of mass ``com``
    (world, m), its velocity ``v`` (world) and angular velocity ``w_body`` (its principal frame),
    principal ``inertia`` and ``mass``, gravity ``g``, the hand's lowest reachable point
    ``hand_low``, and the ``time_left_s`` of the frames not yet run."""
    ke_per_kg = 0.5 * float(v @ v) + 0.5 * float(inertia @ (w_body * w_body)) / mass
    if not (np.all(np.isfinite(com)) and np.isfinite(ke_per_kg) and g > 0):
        return None
    com_max_z = com[2] + ke_per_kg / g
    if com_max_z + DECIDE_SLACK_M >= com0_z + rise_m:
        return None
    if hand_low <= com_max_z + object_radius_m + DECIDE_SLACK_M:
        return None
    v2 = 2.0 * ke_per_kg + 2.0 * g * max(com[2], 0.0)  # speed squared with every joule above z = 0
    if v2 >= max_speed * max_speed:
        return None
    t_fall = (max_speed - math.sqrt(v2)) / g  # the shortest fall off the table that reaches max_speed
    if time_left_s >= t_fall and np.any(np.abs(com[:2]) + object_radius_m + np.sqrt(v2) * time_left_s
                                        >= table_half_xy):
        return None
    return (f"decided: the object cannot rise {rise_m:g} m and the hand cannot reach it "
            f"(frames {f + 1}-{frames - 1} not run)")


def grasp_test_joints(kin, hand_name: str, q_actuated: np.ndarray, params: SimTestParams,
                      parts_obj_m) -> tuple[np.ndarray, np.ndarray]:
    """Every backend's grasp-test input check and joint values: ``(full_q, full_targets)``, the
    grasp's and the squeezed drive targets over all movable joints (mimic joints from their
    sources), in ``kin.joint_names`` order. ValueError for a wrong joint count or no object parts."""
    q_actuated = np.asarray(q_actuated, np.float64).reshape(-1)
    if q_actuated.shape[0] != kin.num_actuated:
        raise ValueError(f"hand {hand_name!r}: expected {kin.num_actuated} joint values, got {q_actuated.shape[0]}")
    if not len(parts_obj_m):
        raise ValueError("the object has no convex parts")
    full_q = kin.full_joint_values(torch.as_tensor(q_actuated[None]))[0].numpy()
    full_t = kin.full_joint_values(torch.as_tensor(squeeze_targets(kin, q_actuated, params)[None]))[0].numpy()
    return full_q, full_t


def check_rollout_targets(targets: np.ndarray, num_actuated: int) -> np.ndarray:
    """A trajectory's (F >= 1, 6 + A) finite drive targets as float64, or ValueError."""
    targets = np.asarray(targets, np.float64)
    if targets.ndim != 2 or targets.shape[1] != ROOT_DOF + num_actuated or not len(targets):
        raise ValueError(f"targets must be (F >= 1, {ROOT_DOF + num_actuated}), got {targets.shape}")
    if not np.all(np.isfinite(targets)):
        raise ValueError("targets contain non-finite values")
    return targets


def finger_chains(spec, model) -> dict[str, str]:
    """Finger link -> the fingertip that ends its chain (the finger's name): every link on a
    chain from the palm to a fingertip, the palm left out (``dexdata.hands.derived.finger_links``)."""
    parent = {j.child: j.parent for j in model.joints}
    out: dict[str, str] = {}
    for tip in spec.fingertips:
        link = tip
        while link != spec.palm_link and link in parent:
            out.setdefault(link, tip)
            link = parent[link]
    return out


def rotation_angle_deg(q1_wxyz: np.ndarray, q2_wxyz: np.ndarray) -> float:
    """Angle (degrees) of the relative rotation between two unit quaternions."""
    d = abs(float(np.dot(np.asarray(q1_wxyz, np.float64), np.asarray(q2_wxyz, np.float64))))
    return float(np.degrees(2.0 * np.arccos(min(1.0, d))))


def pose_is_stable(obs: SettleObservation, params: StableParams) -> bool:
    """A settled candidate is stable when it moved less than ``max_translation_m`` and turned less
    than ``max_rotation_deg``."""
    return bool(obs.translation_m < params.max_translation_m and obs.rotation_deg < params.max_rotation_deg)
