"""Batches of the physics tasks through a backend (no engine import).

:func:`simulate_lift` / :func:`simulate_articulation` label the trajectories of one hand: every
trajectory and object is checked first (bad input fails before any simulation), each trajectory
becomes a batch item (:func:`lift_item`, :func:`articulation_item`: the task's drive targets, the
hold appended), one backend call rolls out the whole batch, and the task verdicts
(:mod:`dexdata.physics.tasks`) turn each observation into a result, in input order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from dexdata.hands.folders import SIM_FLOATING_URDF
from dexdata.physics.cache import hand_model
from dexdata.physics.params import ArticulationParams, LiftParams, RolloutParams, SimParams
from dexdata.physics.registry import DEFAULT_BACKEND, make_backend
from dexdata.physics.tasks import (
    articulation_result,
    articulation_targets,
    finger_chains,
    lift_result,
    lift_targets,
)
from dexdata.physics.types import (
    ArticulatedSimObject,
    ArticulationItem,
    ArticulationResult,
    LiftItem,
    LiftResult,
    SimObject,
    Trajectory,
    check_articulated_object,
    check_object,
    check_trajectory,
)


@dataclass(frozen=True)
class FloatingHand:
    """What the tasks need of a floating hand: its name, actuated joint count and finger chains
    (finger link -> fingertip, :func:`dexdata.physics.tasks.finger_chains`)."""

    name: str
    num_actuated: int
    finger_of: Mapping[str, str]


def floating_hand(model_dir: str | Path) -> FloatingHand:
    """The hand of a ``hand_model`` step folder; FileNotFoundError naming a missing
    ``sim_floating.urdf``."""
    model_dir = Path(model_dir)
    urdf = model_dir / SIM_FLOATING_URDF
    if not urdf.is_file():
        raise FileNotFoundError(f"{urdf}: the floating hand's simulation URDF is missing "
                                f"(build the hand_model step first)")
    spec, model, kin = hand_model(model_dir, urdf)
    return FloatingHand(spec.name, kin.num_actuated, finger_chains(spec, model))


def lift_item(traj: Trajectory, obj: SimObject, num_actuated: int, hand: str, params: LiftParams,
              rollout: RolloutParams, label: str = "trajectory") -> LiftItem:
    """The batch item of one lift trajectory: checked frames (ValueError naming ``label``), the hold
    appended, and the early-stop rise when ``rollout.stop_when_decided``."""
    frames = check_trajectory(traj, num_actuated, hand, label)
    targets = lift_targets(frames, params, rollout.control_hz)
    rise = params.lift_height_m - params.lift_tolerance_m if rollout.stop_when_decided else None
    return LiftItem(targets, obj, int(traj.key_frame), traj.base_pose_world, rise)


def articulation_item(traj: Trajectory, obj: ArticulatedSimObject, num_actuated: int, hand: str,
                      params: ArticulationParams, rollout: RolloutParams,
                      label: str = "trajectory") -> ArticulationItem:
    """The batch item of one articulation trajectory: checked frames, the hold appended."""
    frames = check_trajectory(traj, num_actuated, hand, label)
    targets = articulation_targets(frames, params, rollout.control_hz)
    return ArticulationItem(targets, obj, int(traj.key_frame), traj.base_pose_world)


def _per_trajectory(objects, kind: type, count: int) -> list:
    objs = [objects] * count if isinstance(objects, kind) else list(objects)
    if len(objs) != count:
        raise ValueError(f"{count} trajectories but {len(objs)} objects (give one per trajectory, "
                         f"or a single {kind.__name__})")
    return objs


def simulate_lift(hand_model_dir: str | Path, trajectories: Sequence[Trajectory | Mapping[str, Any]],
                  objects: SimObject | Sequence[SimObject], params: LiftParams | None = None,
                  rollout: RolloutParams | None = None, sim: SimParams | None = None,
                  backend: str = DEFAULT_BACKEND,
                  engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> list[LiftResult]:
    """Label lift trajectories of one hand: one backend batch, one rollout per trajectory (results
    in input order).

    ``objects``: one :class:`SimObject` per trajectory, or a single one shared by all. Every
    trajectory is checked before any simulation, so bad input fails fast (ValueError naming the
    trajectory's index and the problem). ``backend``: a name of
    :func:`dexdata.physics.available_backends`; ``engine_options``: the backends' options
    (:func:`dexdata.physics.engine_options`, e.g. MuJoCo's contact constants).
    """
    params = params or LiftParams()
    rollout = rollout or RolloutParams()
    sim = sim or SimParams()
    objs = _per_trajectory(objects, SimObject, len(trajectories))
    hand = floating_hand(hand_model_dir)
    trajs = [Trajectory.coerce(t) for t in trajectories]
    items = []
    for i, (t, o) in enumerate(zip(trajs, objs)):
        items.append(lift_item(t, o, hand.num_actuated, hand.name, params, rollout, f"trajectory {i}"))
        check_object(o)
    observations = make_backend(backend, engine_options).lift_rollouts(hand_model_dir, items, rollout, sim)
    return [lift_result(obs, t, params, hand.finger_of) for obs, t in zip(observations, trajs)]


def simulate_articulation(hand_model_dir: str | Path, trajectories: Sequence[Trajectory | Mapping[str, Any]],
                          objects: ArticulatedSimObject | Sequence[ArticulatedSimObject],
                          params: ArticulationParams | None = None, rollout: RolloutParams | None = None,
                          sim: SimParams | None = None, backend: str = DEFAULT_BACKEND,
                          engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> list[ArticulationResult]:
    """Label articulation trajectories of one hand: one backend batch, one rollout per trajectory
    (results in input order), each in a fresh scene.

    ``objects``: one :class:`ArticulatedSimObject` per trajectory, or a single one shared by all.
    Every trajectory and object is checked before any simulation, so bad input fails fast
    (ValueError naming the trajectory's index and the problem; FileNotFoundError naming a missing
    object folder or file).
    """
    params = params or ArticulationParams()
    rollout = rollout or RolloutParams()
    sim = sim or SimParams()
    objs = _per_trajectory(objects, ArticulatedSimObject, len(trajectories))
    hand = floating_hand(hand_model_dir)
    trajs = [Trajectory.coerce(t) for t in trajectories]
    items = []
    for i, (t, o) in enumerate(zip(trajs, objs)):
        items.append(articulation_item(t, o, hand.num_actuated, hand.name, params, rollout, f"trajectory {i}"))
        check_articulated_object(o)
    observations = make_backend(backend, engine_options).articulation_rollouts(hand_model_dir, items, rollout, sim)
    return [articulation_result(obs, t, params, hand.finger_of) for obs, t in zip(observations, trajs)]


def simulate_lift_engines(hand_model_dir: str | Path, trajectories: Sequence[Trajectory | Mapping[str, Any]],
                          objects: SimObject | Sequence[SimObject], params: LiftParams | None = None,
                          rollout: RolloutParams | None = None, sim: SimParams | None = None,
                          engines: Sequence[str] = (DEFAULT_BACKEND,),
                          engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, list[LiftResult]]:
    """:func:`simulate_lift` on every engine of ``engines`` (:func:`dexdata.physics.engines_of`),
    one batch each, in that order: engine -> results in input order. A rollout depends on its item
    alone (the backend contract), so each engine's labels are those it gives alone."""
    if not engines:
        raise ValueError("simulate_lift_engines: no engines given")
    return {e: simulate_lift(hand_model_dir, trajectories, objects, params, rollout, sim, backend=e,
                             engine_options=engine_options)
            for e in dict.fromkeys(engines)}


def simulate_articulation_engines(hand_model_dir: str | Path,
                                  trajectories: Sequence[Trajectory | Mapping[str, Any]],
                                  objects: ArticulatedSimObject | Sequence[ArticulatedSimObject],
                                  params: ArticulationParams | None = None, rollout: RolloutParams | None = None,
                                  sim: SimParams | None = None,
                                  engines: Sequence[str] = (DEFAULT_BACKEND,),
                                  engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, list[ArticulationResult]]:
    """:func:`simulate_articulation` on every engine of ``engines``, in that order (as
    :func:`simulate_lift_engines`)."""
    if not engines:
        raise ValueError("simulate_articulation_engines: no engines given")
    return {e: simulate_articulation(hand_model_dir, trajectories, objects, params, rollout, sim, backend=e,
                                     engine_options=engine_options)
            for e in dict.fromkeys(engines)}
