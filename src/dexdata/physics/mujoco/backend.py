"""The MuJoCo C (CPU) backend: :class:`MujocoBackend`, registered as ``"mujoco"``.

A batch runs its items one after another in this process (a process pool can come later), each
on a fresh ``MjData`` of a model compiled once per hand and object geometry, so a result depends
on its item only (:mod:`dexdata.physics.backend`). Articulated objects:
:mod:`dexdata.physics.mujoco.articulated`. Settles and grasp tests: :mod:`dexdata.physics.mujoco.trials`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from dexdata.hands.folders import MODEL_JSON, SIM_FLOATING_URDF, SIM_URDF
from dexdata.physics.cache import per_file_version
from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams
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


@register_backend("mujoco")
class MujocoBackend:
    """MuJoCo (the C engine through the ``mujoco`` package) on the CPU. See
    :mod:`dexdata.physics.backend` for the contract and docs/simulate.md for the mapping.

    Args:
        mujoco: MuJoCo's contact and stepping constants for every model of this backend
            (:class:`MujocoParams`; the defaults if None), e.g. for a calibration against SAPIEN.
    """

    name = "mujoco"

    def __init__(self, mujoco: MujocoParams | None = None) -> None:
        self.mujoco = mujoco or DEFAULT_MUJOCO
        self._rollouts: dict[tuple, MujocoRollout] = {}

    def rollout_simulator(self, hand_model_dir: str | Path, rollout: RolloutParams, sim: SimParams) -> MujocoRollout:
        """The rollout core of a hand, made once per hand file version and parameters."""
        model_dir = Path(hand_model_dir)
        return per_file_version(self._rollouts, (model_dir / SIM_FLOATING_URDF, model_dir / MODEL_JSON),
                                ("rollout", rollout, sim), lambda: MujocoRollout(model_dir, rollout, sim, self.mujoco))

    def lift_rollouts(self, hand_model_dir: str | Path, items: Sequence[LiftItem], rollout: RolloutParams,
                      sim: SimParams) -> list[RolloutObservation]:
        simulator = self.rollout_simulator(hand_model_dir, rollout, sim)
        return [simulator.run(it.targets, it.obj, key_frame=it.key_frame, base_pose_world=it.base_pose_world,
                              stop_below_rise_m=it.stop_below_rise_m) for it in items]

    def articulation_rollouts(self, hand_model_dir: str | Path, items: Sequence[ArticulationItem],
                              rollout: RolloutParams, sim: SimParams) -> list[ArticulationObservation]:
        simulator = self.rollout_simulator(hand_model_dir, rollout, sim)
        return [simulator.run_articulated(it.targets, it.obj, key_frame=it.key_frame,
                                          base_pose_world=it.base_pose_world) for it in items]

    def grasp_tests(self, hand_model_dir: str | Path, items: Sequence[GraspTestItem], params: SimTestParams,
                    sim: SimParams) -> list[SimTestResult]:
        simulator = self.grasp_simulator(hand_model_dir, params, sim)
        return [simulator.test(it.root_world, it.q_actuated, it.object_world, it.parts_obj_m) for it in items]

    def grasp_simulator(self, hand_model_dir: str | Path, params: SimTestParams, sim: SimParams) -> MujocoGraspTest:
        """The grasp test of a hand, made once per hand file version and parameters."""
        model_dir = Path(hand_model_dir)
        return per_file_version(self._rollouts, (model_dir / SIM_URDF, model_dir / MODEL_JSON),
                                ("grasp", params, sim), lambda: MujocoGraspTest(model_dir, params, sim, self.mujoco))

    def settle_poses(self, items: Sequence[SettleItem], params: StableParams,
                     sim: SimParams) -> list[SettleObservation]:
        return [SettleObservation(*settle(it.parts_obj_m, it.transform_table, params, sim, self.mujoco))
                for it in items]
