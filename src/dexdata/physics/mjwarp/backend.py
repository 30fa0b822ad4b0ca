"""The MuJoCo Warp backend: :class:`MjwarpBackend`, registered as ``"mjwarp"``.

The mujoco backend's model (:mod:`dexdata.physics.mujoco.model`, the same hand, object, table and
:class:`~dexdata.physics.mujoco.params.MujocoParams`) in N worlds of one MuJoCo Warp model per call
(:mod:`~dexdata.physics.mjwarp.worlds`: objects in fixed mesh slots), on a GPU when warp sees one:

* :meth:`MjwarpBackend.lift_rollouts`: :class:`~dexdata.physics.mjwarp.lift.LiftWorlds`, the
  items in chunks of ``worlds_per_call`` worlds, the observations reduced on the device;
* :meth:`MjwarpBackend.grasp_tests`: :class:`~dexdata.physics.mjwarp.grasp.GraspWorlds`, the settle
  of every item as a world, then items x 6 directions as worlds;
* :meth:`MjwarpBackend.settle_poses`: delegated to the CPU mujoco settle (the same model; a settle
  is ~0.1 s of CPU and not where the time goes);
* :meth:`MjwarpBackend.articulation_rollouts`: :class:`~dexdata.physics.mjwarp.articulated.ArticulationWorlds`,
  one MuJoCo Warp model per articulated object version (the mujoco backend's compiled model of
  it), that object's items as its worlds in chunks of ``worlds_per_call``.

A world depends on its item only: contacts and constraints are per world, the shared contact pool
(``naconmax``) is sized ``naconmax_per_world`` x worlds, and a full buffer labels every affected
world ``unstable`` (naming the overflow) after ``overflow_retries`` reruns with doubled buffers.
Docs: docs/simulate.md, "The mjwarp backend".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from dexdata.hands.folders import MODEL_JSON, SIM_FLOATING_URDF, SIM_URDF
from dexdata.kernels_setup import init_warp
from dexdata.physics.mjwarp.articulated import ArticulationWorlds, model_groups
from dexdata.physics.mjwarp.grasp import GraspWorlds
from dexdata.physics.mjwarp.lift import Buffers, LiftWorlds, overflow_flagged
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

DEFAULT_WORLDS_PER_CALL = 4096
DEFAULT_OBJECT_SLOTS = 24  # config/gpu.yaml's CoACD max_convex_hull (config.yaml: 16)


def default_device() -> str:
    """"cuda" when warp sees a CUDA device, else "cpu"."""
    import warp as wp

    return "cuda" if wp.get_cuda_device_count() > 0 else "cpu"


@register_backend("mjwarp")
class MjwarpBackend:
    """MuJoCo Warp (``mujoco_warp``) on a GPU, or warp's CPU device. See
    :mod:`dexdata.physics.backend` for the contract and docs/simulate.md for the mapping.

    Args:
        device: a warp device ("cuda", "cuda:1", "cpu"); None: :func:`default_device`.
        worlds_per_call: the most worlds one MuJoCo Warp call steps (a batch is chunked; also the
            fixed leading dimension of the batched model fields, so kernels compile once).
        naconmax_per_world, njmax_per_world: contact and constraint buffer sizes per world.
        object_slots: mesh slots of the object body (an object with more convex parts is a bad item).
        overflow_retries: reruns of a chunk with doubled buffers after an overflow (then the
            affected items are labelled ``unstable``).
        kernel_cache: warp's kernel cache folder (:func:`dexdata.kernels_setup.init_warp`; None:
            warp's default).
        mujoco: the mujoco backend's constants (:class:`MujocoParams`; defaults if None).
    """

    name = "mjwarp"

    def __init__(self, device: str | None = None, worlds_per_call: int = DEFAULT_WORLDS_PER_CALL,
                 naconmax_per_world: int = 96, njmax_per_world: int = 512, object_slots: int = DEFAULT_OBJECT_SLOTS,
                 overflow_retries: int = 1, kernel_cache: str | Path | None = None,
                 mujoco: MujocoParams | Mapping[str, Any] | None = None) -> None:

        if worlds_per_call < 1 or naconmax_per_world < 1 or njmax_per_world < 1 or object_slots < 1:
            raise ValueError("MjwarpBackend: worlds_per_call, naconmax_per_world, njmax_per_world and object_slots "
                             "must be >= 1")
        init_warp(kernel_cache)
        self.device = device or default_device()
        self.worlds_per_call = int(worlds_per_call)
        self.naconmax_per_world = int(naconmax_per_world)
        self.njmax_per_world = int(njmax_per_world)
        self.object_slots = int(object_slots)
        self.overflow_retries = int(overflow_retries)
        self.mujoco = as_mujoco_params(mujoco)
        self._sims: dict[tuple, object] = {}

    def _buffers(self):

        return Buffers(self.naconmax_per_world, self.njmax_per_world)

    # -- lift -----------------------------------------------------------------------------------
    def lift_worlds(self, hand_model_dir: str | Path, rollout: RolloutParams, sim: SimParams):
        """The lift worlds of a hand, made once per hand file version and parameters."""

        model_dir = Path(hand_model_dir)

        def make():
            return LiftWorlds(MujocoRollout(model_dir, rollout, sim, self.mujoco), self.object_slots,
                              self.worlds_per_call, self.device)

        return per_file_version(self._sims, (model_dir / SIM_FLOATING_URDF, model_dir / MODEL_JSON),
                                ("lift", rollout, sim), make)

    def lift_rollouts(self, hand_model_dir: str | Path, items: Sequence[LiftItem], rollout: RolloutParams,
                      sim: SimParams) -> list[RolloutObservation]:
        worlds = self.lift_worlds(hand_model_dir, rollout, sim)
        checked = [worlds.check(it, i) for i, it in enumerate(items)]  # every item before any runs
        return self._chunked(list(zip(items, checked)), worlds.run, self.worlds_per_call)

    def _chunked(self, items: list, run, size: int) -> list:
        """``run(chunk, buffers)`` over chunks of ``size``; a chunk with an overflow reason rerun
        with doubled buffers up to ``overflow_retries`` times (its affected results replaced)."""

        out: list = []
        for start in range(0, len(items), size):
            chunk = items[start:start + size]
            buffers = self._buffers()
            results = run(chunk, buffers)
            for _ in range(self.overflow_retries):
                bad = [i for i, r in enumerate(results) if overflow_flagged(r)]
                if not bad:
                    break
                buffers = buffers.doubled()
                again = run([chunk[i] for i in bad], buffers)
                for i, r in zip(bad, again):
                    results[i] = r
            out.extend(results)
        return out

    # -- articulation ---------------------------------------------------------------------------
    def articulation_worlds(self, hand_model_dir: str | Path, rollout: RolloutParams, sim: SimParams):
        """The articulation worlds of a hand, made once per hand file version and parameters."""

        model_dir = Path(hand_model_dir)

        def make():
            return ArticulationWorlds(MujocoRollout(model_dir, rollout, sim, self.mujoco), self.worlds_per_call,
                                      self.device)

        return per_file_version(self._sims, (model_dir / SIM_FLOATING_URDF, model_dir / MODEL_JSON),
                                ("articulation", rollout, sim), make)

    def articulation_rollouts(self, hand_model_dir: str | Path, items: Sequence[ArticulationItem],
                              rollout: RolloutParams, sim: SimParams) -> list[ArticulationObservation]:
        """One MuJoCo Warp model per articulated object version (:func:`model_groups`), its items
        as worlds in chunks of ``worlds_per_call``; the results in item order."""
        worlds = self.articulation_worlds(hand_model_dir, rollout, sim)
        checked = [worlds.check(it, i) for i, it in enumerate(items)]  # every item before any runs
        out: list = [None] * len(items)
        for group in model_groups(checked):
            results = self._chunked([(items[i], checked[i]) for i in group], worlds.run, self.worlds_per_call)
            for i, r in zip(group, results):
                out[i] = r
        return out

    # -- grasp test -----------------------------------------------------------------------------
    def grasp_worlds(self, hand_model_dir: str | Path, params: SimTestParams, sim: SimParams):
        """The grasp-test worlds of a hand, made once per hand file version and parameters."""

        model_dir = Path(hand_model_dir)

        def make():
            # a grasp is 6 direction worlds: the batch holds at least one grasp's
            return GraspWorlds(MujocoGraspTest(model_dir, params, sim, self.mujoco), self.object_slots,
                               max(self.worlds_per_call, 6), self.device)

        return per_file_version(self._sims, (model_dir / SIM_URDF, model_dir / MODEL_JSON), ("grasp", params, sim),
                                make)

    def grasp_tests(self, hand_model_dir: str | Path, items: Sequence[GraspTestItem], params: SimTestParams,
                    sim: SimParams) -> list[SimTestResult]:
        worlds = self.grasp_worlds(hand_model_dir, params, sim)
        checked = [worlds.check(it, i) for i, it in enumerate(items)]
        per_chunk = max(1, self.worlds_per_call // 6)  # 6 direction worlds per item
        return self._chunked(list(zip(items, checked)), worlds.run, per_chunk)

    # -- settle ---------------------------------------------------------------------------------
    def settle_poses(self, items: Sequence[SettleItem], params: StableParams,
                     sim: SimParams) -> list[SettleObservation]:
        """The CPU mujoco settle (:func:`dexdata.physics.mujoco.trials.settle`), item by item."""
        return [SettleObservation(*settle(it.parts_obj_m, it.transform_table, params, sim, self.mujoco))
                for it in items]
