"""The SAPIEN 3 PhysX CPU backend: :class:`SapienBackend`, registered as ``"sapien"``.

One CPU scene at a time, items in order, and every item in scenes of its own, so a result depends
on its item only (never on the batch, its order or what ran before): each lift or articulation
rollout in a fresh scene (:class:`~dexdata.physics.sapien.rollout.TrajectorySimulator`, one per
hand and parameters, kept between calls while the hand's files are unchanged), each grasp test's
settle and each of its six directions in a fresh scene
(:class:`~dexdata.physics.sapien.grasp_test.GraspSimulator`), each stable-pose candidate in a
fresh scene (:func:`~dexdata.physics.sapien.stable.settle`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from dexdata.hands.folders import MODEL_JSON, SIM_FLOATING_URDF
from dexdata.physics.cache import per_file_version
from dexdata.physics.params import RolloutParams, SimParams, SimTestParams, StableParams
from dexdata.physics.registry import register_backend
from dexdata.physics.sapien.grasp_test import GraspSimulator
from dexdata.physics.sapien.rollout import TrajectorySimulator
from dexdata.physics.sapien.stable import settle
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


@register_backend("sapien")
class SapienBackend:
    """SAPIEN 3 PhysX on the CPU, physics only (no renderer). See :mod:`dexdata.physics.backend`."""

    name = "sapien"

    def __init__(self) -> None:
        self._simulators: dict[tuple, TrajectorySimulator] = {}

    def trajectory_simulator(self, hand_model_dir: str | Path, rollout: RolloutParams,
                             sim: SimParams) -> TrajectorySimulator:
        """The rollout simulator of a hand, made once per hand file version and parameters."""
        model_dir = Path(hand_model_dir)
        return per_file_version(self._simulators, (model_dir / SIM_FLOATING_URDF, model_dir / MODEL_JSON),
                                (rollout, sim), lambda: TrajectorySimulator(model_dir, rollout, sim))

    def lift_rollouts(self, hand_model_dir: str | Path, items: Sequence[LiftItem], rollout: RolloutParams,
                      sim: SimParams) -> list[RolloutObservation]:
        simulator = self.trajectory_simulator(hand_model_dir, rollout, sim)
        return [simulator.run(it.targets, it.obj, key_frame=it.key_frame, base_pose_world=it.base_pose_world,
                              stop_below_rise_m=it.stop_below_rise_m) for it in items]

    def articulation_rollouts(self, hand_model_dir: str | Path, items: Sequence[ArticulationItem],
                              rollout: RolloutParams, sim: SimParams) -> list[ArticulationObservation]:
        simulator = self.trajectory_simulator(hand_model_dir, rollout, sim)
        return [simulator.run_articulated(it.targets, it.obj, key_frame=it.key_frame,
                                          base_pose_world=it.base_pose_world) for it in items]

    def grasp_tests(self, hand_model_dir: str | Path, items: Sequence[GraspTestItem], params: SimTestParams,
                    sim: SimParams) -> list[SimTestResult]:
        simulator = GraspSimulator(hand_model_dir, params, sim)
        return [simulator.test(it.root_world, it.q_actuated, it.object_world, it.parts_obj_m) for it in items]

    def settle_poses(self, items: Sequence[SettleItem], params: StableParams,
                     sim: SimParams) -> list[SettleObservation]:
        return [SettleObservation(*settle(it.parts_obj_m, it.transform_table, params, sim)) for it in items]
