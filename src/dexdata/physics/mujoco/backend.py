"""The MuJoCo C (CPU) backend: :class:`MujocoBackend`, registered as ``"mujoco"``.

A batch runs its items one after another, each on a fresh ``MjData`` of a model compiled once per
hand and object geometry, so a result depends on its item only (:mod:`dexdata.physics.backend`);
with ``workers`` > 1 a batch fans out over that many processes (spawned, each its own models:
contiguous chunks of the items, the results joined in item order), the same results field for
field (all but ``wall_seconds``) as in one process. Articulated objects:
:mod:`dexdata.physics.mujoco.articulated`. Settles and grasp tests: :mod:`dexdata.physics.mujoco.trials`.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Mapping, Sequence

from dexdata.hands.folders import MODEL_JSON, SIM_FLOATING_URDF, SIM_URDF
from dexdata.physics.cache import per_file_version
from dexdata.physics.mujoco.params import MujocoParams, as_mujoco_params
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.mujoco.trials import MujocoGraspTest, settle
from dexdata.physics.params import RolloutParams, SimParams, SimTestParams, StableParams
from dexdata.physics.registry import register_backend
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


MIN_ITEMS_PER_WORKER = 4  # a worker's start-up (~3 s) is worth about this many rollouts


def _run_chunk(mujoco: MujocoParams, call: str, items: list, *args) -> list:
    """One worker's chunk: ``MujocoBackend(mujoco).<call>`` in this (spawned) process, items in order."""
    backend = MujocoBackend(mujoco)
    if call == "settle_poses":
        return backend.settle_poses(items, *args)
    hand_model_dir, *rest = args
    return getattr(backend, call)(hand_model_dir, items, *rest)


@register_backend("mujoco")
class MujocoBackend:
    """MuJoCo (the C engine through the ``mujoco`` package) on the CPU. See
    :mod:`dexdata.physics.backend` for the contract and docs/simulate.md for the mapping.

    Args:
        mujoco: MuJoCo's contact and stepping constants for every model of this backend
            (:class:`MujocoParams` or a mapping of its fields, config ``simulate.mujoco``; the
            defaults if None), e.g. for a calibration against SAPIEN.
        workers: processes a batch fans out over (1: this process). A worker costs a few seconds
            to start (Python, MuJoCo, torch imports, the hand parsed again), so a batch gets at
            most one worker per :data:`MIN_ITEMS_PER_WORKER` items.
    """

    name = "mujoco"

    def __init__(self, mujoco: MujocoParams | Mapping[str, Any] | None = None, workers: int = 1) -> None:
        self.mujoco = as_mujoco_params(mujoco)
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"MujocoBackend: workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self._rollouts: dict[tuple, MujocoRollout] = {}

    def _fan_out(self, call: str, items: Sequence, *args) -> list | None:
        """``call`` over contiguous chunks of ``items`` in worker processes, results in item order;
        None when the batch runs in this process (one worker, or too few items for two)."""
        n = min(self.workers, len(items) // MIN_ITEMS_PER_WORKER)
        if n < 2:
            return None
        size = math.ceil(len(items) / n)
        chunks = [list(items[i:i + size]) for i in range(0, len(items), size)]
        with ProcessPoolExecutor(len(chunks), mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_run_chunk, self.mujoco, call, chunk, *args) for chunk in chunks]
            return [r for f in futures for r in f.result()]

    def rollout_simulator(self, hand_model_dir: str | Path, rollout: RolloutParams, sim: SimParams) -> MujocoRollout:
        """The rollout core of a hand, made once per hand file version and parameters."""
        model_dir = Path(hand_model_dir)
        return per_file_version(self._rollouts, (model_dir / SIM_FLOATING_URDF, model_dir / MODEL_JSON),
                                ("rollout", rollout, sim), lambda: MujocoRollout(model_dir, rollout, sim, self.mujoco))

    def lift_rollouts(self, hand_model_dir: str | Path, items: Sequence[LiftItem], rollout: RolloutParams,
                      sim: SimParams) -> list[RolloutObservation]:
        fanned = self._fan_out("lift_rollouts", items, hand_model_dir, rollout, sim)
        if fanned is not None:
            return fanned
        simulator = self.rollout_simulator(hand_model_dir, rollout, sim)
        return [simulator.run(it.targets, it.obj, key_frame=it.key_frame, base_pose_world=it.base_pose_world,
                              stop_below_rise_m=it.stop_below_rise_m) for it in items]

    def articulation_rollouts(self, hand_model_dir: str | Path, items: Sequence[ArticulationItem],
                              rollout: RolloutParams, sim: SimParams) -> list[ArticulationObservation]:
        fanned = self._fan_out("articulation_rollouts", items, hand_model_dir, rollout, sim)
        if fanned is not None:
            return fanned
        simulator = self.rollout_simulator(hand_model_dir, rollout, sim)
        return [simulator.run_articulated(it.targets, it.obj, key_frame=it.key_frame,
                                          base_pose_world=it.base_pose_world) for it in items]

    def grasp_tests(self, hand_model_dir: str | Path, items: Sequence[GraspTestItem], params: SimTestParams,
                    sim: SimParams) -> list[SimTestResult]:
        fanned = self._fan_out("grasp_tests", items, hand_model_dir, params, sim)
        if fanned is not None:
            return fanned
        simulator = self.grasp_simulator(hand_model_dir, params, sim)
        return [simulator.test(it.root_world, it.q_actuated, it.object_world, it.parts_obj_m) for it in items]

    def grasp_simulator(self, hand_model_dir: str | Path, params: SimTestParams, sim: SimParams) -> MujocoGraspTest:
        """The grasp test of a hand, made once per hand file version and parameters."""
        model_dir = Path(hand_model_dir)
        return per_file_version(self._rollouts, (model_dir / SIM_URDF, model_dir / MODEL_JSON),
                                ("grasp", params, sim), lambda: MujocoGraspTest(model_dir, params, sim, self.mujoco))

    def settle_poses(self, items: Sequence[SettleItem], params: StableParams,
                     sim: SimParams) -> list[SettleObservation]:
        fanned = self._fan_out("settle_poses", items, params, sim)
        if fanned is not None:
            return fanned
        return [SettleObservation(*settle(it.parts_obj_m, it.transform_table, params, sim, self.mujoco))
                for it in items]
