"""The batched protocol a physics backend implements (no engine import).

A backend is one physics engine behind four calls. Each takes a batch (a sequence) of items and
returns a list with one entry per item, **in the same order as the items**:

* :meth:`PhysicsBackend.lift_rollouts` (rigid objects) and
  :meth:`PhysicsBackend.articulation_rollouts` (articulated objects): one floating hand (its
  ``hand_model`` folder), one rollout per item. An item (:class:`~dexdata.physics.types.LiftItem`,
  :class:`~dexdata.physics.types.ArticulationItem`) holds everything that differs between rollouts:
  the (F, 6 + A) drive targets (the task's hold already appended), the object and its start pose,
  the floating base's pose, the key frame and, for lifts, the rise below which a decided rollout
  may stop early. The result is the task-agnostic observation
  (:class:`~dexdata.physics.types.RolloutObservation`, :class:`~dexdata.physics.types.ArticulationObservation`);
  the verdicts are :mod:`dexdata.physics.tasks`, shared by every backend.
* :meth:`PhysicsBackend.grasp_tests`: the 6-direction grasp test of one hand's fixed-base
  ``sim.urdf``, one :class:`~dexdata.physics.types.GraspTestItem` per grasp ->
  :class:`~dexdata.physics.types.SimTestResult`.
* :meth:`PhysicsBackend.settle_poses`: stable-pose candidates dropped on a table, one
  :class:`~dexdata.physics.types.SettleItem` per candidate ->
  :class:`~dexdata.physics.types.SettleObservation`.

Contract:

* **Order**: ``result[i]`` belongs to ``items[i]``; a backend may run the items in any grouping
  (one at a time on a CPU, N worlds at once on a GPU, with a different object in each world).
* **Independence and determinism**: a rollout (lift, articulation) or a settle depends only on
  its item and the parameters: the same item gives the same observation, field for field (all but
  ``wall_seconds``), alone in a batch of one or anywhere in a larger batch, in this process or
  another. The SAPIEN backend runs each in a fresh scene. The SAPIEN **grasp test** is the one
  exception, kept as it was so that outputs do not change: it reuses one scene for the items of a
  call, in order, so a grasp's result can depend on the grasps before it in the same call (issue
  #13); callers pass one hand's grasps, sorted by object, in one call.
* **Caching**: hand-level setup (parsed URDFs, kinematics, joint maps) is the backend's to cache
  between calls, keyed by the files' versions; nothing cached may change a result.
* **Parameters**: the backend-neutral dataclasses of :mod:`dexdata.physics.params`; units and
  frames are in the field names (``_m``, ``_rad``, ``_world``, ``_obj``).
* **Errors**: a missing model file raises FileNotFoundError naming it; bad items raise ValueError
  before the batch runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

from dexdata.physics.params import RolloutParams, SimParams, SimTestParams, StableParams
from dexdata.physics.types import (
    ArticulationItem,
    ArticulationObservation,
    GraspTestItem,
    LiftItem,
    RolloutObservation,
    SettleItem,
    SettleObservation,
    SimTestResult,
)


@runtime_checkable
class PhysicsBackend(Protocol):
    """One physics engine behind the batched task calls (module docstring: the contract)."""

    name: str  # the registry name (set by dexdata.physics.register_backend)

    def lift_rollouts(self, hand_model_dir: str | Path, items: Sequence[LiftItem], rollout: RolloutParams,
                      sim: SimParams) -> list[RolloutObservation]:
        """Roll out each item with the floating hand of ``hand_model_dir`` (``sim_floating.urdf``)."""
        ...

    def articulation_rollouts(self, hand_model_dir: str | Path, items: Sequence[ArticulationItem],
                              rollout: RolloutParams, sim: SimParams) -> list[ArticulationObservation]:
        """Roll out each item (an articulated object, root fixed) with the floating hand."""
        ...

    def grasp_tests(self, hand_model_dir: str | Path, items: Sequence[GraspTestItem], params: SimTestParams,
                    sim: SimParams) -> list[SimTestResult]:
        """The 6-direction test of each grasp with the fixed-base hand of ``hand_model_dir`` (``sim.urdf``)."""
        ...

    def settle_poses(self, items: Sequence[SettleItem], params: StableParams,
                     sim: SimParams) -> list[SettleObservation]:
        """Drop each candidate on the table and let it settle for ``params.settle_time_s``."""
        ...
