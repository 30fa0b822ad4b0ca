"""The one place of dexdata that knows a physics engine.

Backend-neutral (no engine import): parameters (:mod:`~dexdata.physics.params`), inputs,
batch items, observations and results (:mod:`~dexdata.physics.types`), the tasks' pure logic
(:mod:`~dexdata.physics.tasks`), the batched protocol a backend implements
(:mod:`~dexdata.physics.backend`, where the contract is documented), the registry
(:mod:`~dexdata.physics.registry`) and the task batches (:mod:`~dexdata.physics.batch`). One
sub-package per engine: :mod:`dexdata.physics.sapien` (SAPIEN 3 PhysX CPU), imported by
``get_backend("sapien")`` on first use.

    from dexdata.physics import get_backend, simulate_lift
    results = simulate_lift(model_dir, trajectories, objects, backend="sapien")
"""

from dexdata.physics.backend import PhysicsBackend
from dexdata.physics.batch import (
    FloatingHand,
    floating_hand,
    simulate_articulation,
    simulate_articulation_engines,
    simulate_lift,
    simulate_lift_engines,
)
from dexdata.physics.params import (
    ArticulationParams,
    LiftParams,
    RolloutParams,
    SimParams,
    SimTestParams,
    StableParams,
)
from dexdata.physics.registry import (
    DEFAULT_BACKEND,
    available_backends,
    MUJOCO_ENGINES,
    deciding_engines,
    engine_options,
    engines_of,
    get_backend,
    make_backend,
    register_backend,
)
from dexdata.physics.types import (
    ARTICULATION_FAILURE_REASONS,
    DIRECTION_NAMES,
    FAILURE_REASONS,
    GRAVITY_DIRECTIONS,
    ROOT_DOF,
    ArticulatedSimObject,
    ArticulationItem,
    ArticulationObservation,
    ArticulationResult,
    GraspTestItem,
    LiftItem,
    LiftResult,
    PoseCheck,
    RolloutObservation,
    SettleItem,
    SettleObservation,
    SimObject,
    SimTestResult,
    Trajectory,
)

__all__ = [
    "ARTICULATION_FAILURE_REASONS", "DEFAULT_BACKEND", "DIRECTION_NAMES", "MUJOCO_ENGINES", "FAILURE_REASONS", "GRAVITY_DIRECTIONS",
    "ROOT_DOF", "ArticulatedSimObject", "ArticulationItem", "ArticulationObservation", "ArticulationParams",
    "ArticulationResult", "FloatingHand", "GraspTestItem", "LiftItem", "LiftParams", "LiftResult", "PhysicsBackend",
    "PoseCheck", "RolloutObservation", "RolloutParams", "SettleItem", "SettleObservation", "SimObject",
    "SimParams", "SimTestParams", "SimTestResult", "StableParams", "Trajectory", "available_backends",
    "deciding_engines", "engine_options", "engines_of", "floating_hand", "get_backend", "make_backend",
    "register_backend", "simulate_articulation",
    "simulate_articulation_engines", "simulate_lift", "simulate_lift_engines",
]
