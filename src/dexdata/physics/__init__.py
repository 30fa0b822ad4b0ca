"""The one place of dexdata that knows a physics engine.

Backend-neutral (no engine import): parameters (:mod:`~dexdata.physics.params`), inputs,
batch items, observations and results (:mod:`~dexdata.physics.types`), the tasks' pure logic
(:mod:`~dexdata.physics.tasks`), the batched protocol a backend implements
(:mod:`~dexdata.physics.backend`, where the contract is documented), the registry
(:mod:`~dexdata.physics.registry`) and the task batches (:mod:`~dexdata.physics.batch`). One
sub-package per engine: :mod:`dexdata.physics.sapien` (SAPIEN 3 PhysX CPU), imported by
``get_backend("sapien")`` on first use.

Importing the package (or :mod:`~dexdata.physics.registry`, which the Snakefile reads when it
loads) imports neither torch nor warp: the parameters and the registry load at once, the names of
the heavier modules (batch, types, backend: torch, warp, trimesh) on first access, each from the
module :data:`LAZY` names, as ``get_backend`` imports an engine on first use.

    from dexdata.physics import get_backend, simulate_lift
    results = simulate_lift(model_dir, trajectories, objects, backend="sapien")
"""

from __future__ import annotations

from dexdata.lazy import lazy_names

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
    MUJOCO_ENGINES,
    available_backends,
    deciding_engines,
    engine_options,
    engines_of,
    get_backend,
    make_backend,
    register_backend,
)

# name -> the module that defines it, imported on the name's first access (PEP 562): these
# modules import torch and warp (hand kinematics, the per-hand caches), which every Snakemake start
# would otherwise pay for, twice per SLURM job (docs/scaling.md)
LAZY: dict[str, str] = {
    **dict.fromkeys(("PhysicsBackend",), "dexdata.physics.backend"),
    **dict.fromkeys(("FloatingHand", "floating_hand", "simulate_articulation", "simulate_articulation_engines",
                     "simulate_lift", "simulate_lift_engines"), "dexdata.physics.batch"),
    **dict.fromkeys(("ARTICULATION_FAILURE_REASONS", "DIRECTION_NAMES", "FAILURE_REASONS", "GRAVITY_DIRECTIONS",
                     "ROOT_DOF", "ArticulatedSimObject", "ArticulationItem", "ArticulationObservation",
                     "ArticulationResult", "GraspTestItem", "LiftItem", "LiftResult", "PoseCheck",
                     "RolloutObservation", "SettleItem", "SettleObservation", "SimObject", "SimTestResult",
                     "Trajectory"), "dexdata.physics.types"),
}


__getattr__, __dir__ = lazy_names(__name__, LAZY, globals())


__all__ = sorted([
    "ArticulationParams", "LiftParams", "RolloutParams", "SimParams", "SimTestParams", "StableParams",
    "DEFAULT_BACKEND", "MUJOCO_ENGINES", "available_backends", "deciding_engines", "engine_options", "engines_of",
    "get_backend", "make_backend", "register_backend", *LAZY,
])
