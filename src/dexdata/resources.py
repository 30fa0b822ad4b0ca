"""Job cost models: the ``runtime`` [min] and ``mem_mb`` [MB] a heavy job declares, from its input.

A cluster (the SLURM profile, docs/scaling.md) kills a job that outlives its declared runtime or
memory, so a job whose input is large must say so: a CoACD job on a scanned object of 20,000
faces runs minutes where a procedural shape takes seconds. Each heavy rule's cost is linear in one
measure of its input (its *units*): input megabytes for ``prepare_object``, prepared faces for
``decompose_object``, optimisation start-steps for ``seed_grasps``, rows for the planning and
simulation jobs (times the engines' relative rollout cost, :func:`engine_rollouts`: a job rolls
every row out once per engine of ``simulate.backend`` and ``simulate.require``), Adam steps for
``train_dexsimple``. The constants (:data:`COSTS`) are measured
on the 2-core AMD EPYC machine (``benchmarks/job_cost.py``: scan-like meshes through the asset
jobs, and the Snakemake benchmark files of a default run, fitted per rule; docs/benchmarks.md).

What a job declares (:func:`declare`): the measured cost times ``safety`` (config
``resources.safety_factor``, default 3: slower nodes, shared cores, noise), times the attempt
number (Snakemake's ``--retries`` reruns a killed job with more), and at least the floors
(``resources.min_runtime_min``, ``resources.min_mem_mb``).

Units are read from the job's input files (:func:`prepared_faces`, :func:`parquet_rows`) when the
job is about to run: at planning time the files may not exist yet, and these functions then raise
``FileNotFoundError`` naming the declared input, which Snakemake turns into a value it evaluates
again once the input is there.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence


@dataclass(frozen=True)
class Cost:
    """A job's measured cost: ``fixed_s + per_unit_s * units`` seconds, ``fixed_mb + per_unit_mb *
    units`` MB peak RSS, with ``unit`` naming what is counted."""

    unit: str
    fixed_s: float
    per_unit_s: float
    fixed_mb: float
    per_unit_mb: float = 0.0

    def seconds(self, units: float) -> float:
        return self.fixed_s + self.per_unit_s * max(0.0, float(units))

    def megabytes(self, units: float) -> float:
        return self.fixed_mb + self.per_unit_mb * max(0.0, float(units))


# CPU: measured on the 2-core AMD EPYC (no GPU) machine, each model covering every job measured
# there (docs/benchmarks.md, "Job costs"). CUDA: the seed optimisation from the H100 seed benchmark
# (38,951 Shadow grasps per minute at 6000 steps: 2.6e-7 s per start-step, 4x margin); the other
# device rules keep their CPU model on CUDA, an upper bound until the GPU-scale issue measures them.
COSTS: dict[str, dict[str, Cost]] = {
    "prepare_object": {"cpu": Cost("input MB", fixed_s=5.0, per_unit_s=1.0, fixed_mb=400.0, per_unit_mb=30.0)},
    "decompose_object": {"cpu": Cost("prepared faces", fixed_s=10.0, per_unit_s=0.03, fixed_mb=400.0,
                                     per_unit_mb=0.01)},
    "check_object_poses": {"cpu": Cost("pose checks", fixed_s=12.0, per_unit_s=0.5, fixed_mb=300.0)},
    "seed_grasps": {"cpu": Cost("start-steps", fixed_s=60.0, per_unit_s=1.5e-3, fixed_mb=1000.0),
                    "cuda": Cost("start-steps", fixed_s=120.0, per_unit_s=1e-6, fixed_mb=4000.0)},
    "grasp_tests": {"cpu": Cost("starts", fixed_s=0.0, per_unit_s=0.2, fixed_mb=0.0)},
    "plan_trajectories": {"cpu": Cost("grasps", fixed_s=100.0, per_unit_s=6.0, fixed_mb=900.0)},
    "simulate_lift": {"cpu": Cost("rollouts", fixed_s=60.0, per_unit_s=0.5, fixed_mb=500.0)},
    "propose": {"cpu": Cost("proposals", fixed_s=40.0, per_unit_s=0.1, fixed_mb=900.0)},
    "train_dexsimple": {"cpu": Cost("Adam steps", fixed_s=60.0, per_unit_s=1.2, fixed_mb=1000.0)},
}


# Rollout time of each physics engine relative to SAPIEN's, whose rollouts the simulate_lift model
# measured: benchmarks/sim_filter.py on the 61 lifts of a default run, loaded 2-core AMD EPYC, SAPIEN
# 12.6 and MuJoCo (1600 Hz, 16 substeps) 1.9 rollouts/s (docs/simulate.md, "Calibration").
# An engine not listed counts as the costliest one listed.
ENGINE_ROLLOUT_COST = {"sapien": 1.0, "mujoco": 6.6}
MEASURED_MUJOCO_SUBSTEPS = 16  # the substeps of the mujoco entry above; MuJoCo's cost grows with them


def engine_rollouts(rows: float, engines: Sequence[str], mujoco_substeps: int = MEASURED_MUJOCO_SUBSTEPS) -> float:
    """SAPIEN-equivalent rollouts of a simulate job: each row is rolled out once per engine
    (``simulate.backend`` and ``simulate.require``, :func:`dexdata.physics.engines_of`), each
    engine at its :data:`ENGINE_ROLLOUT_COST`, MuJoCo's scaled by ``mujoco_substeps``
    (``simulate.mujoco.substeps``) over the measured :data:`MEASURED_MUJOCO_SUBSTEPS`."""
    if not engines:
        raise ValueError("a simulate job runs at least one engine")
    if not (isinstance(mujoco_substeps, int) and mujoco_substeps >= 1):
        raise ValueError(f"simulate.mujoco.substeps must be an integer >= 1, got {mujoco_substeps!r}")
    worst = max(ENGINE_ROLLOUT_COST.values())
    cost = {**ENGINE_ROLLOUT_COST, "mujoco": ENGINE_ROLLOUT_COST["mujoco"] * mujoco_substeps / MEASURED_MUJOCO_SUBSTEPS}
    return float(rows) * sum(cost.get(e, max(worst, cost["mujoco"])) for e in dict.fromkeys(engines))


def cost_of(rule: str, device: str = "cpu") -> Cost:
    """The cost model of ``rule`` on ``device`` ("cpu", "cuda" or "cuda:N"); CPU where no device
    model is measured."""
    models = COSTS.get(rule)
    if models is None:
        raise KeyError(f"no cost model for rule {rule!r} (modelled: {sorted(COSTS)})")
    kind = "cuda" if str(device).startswith("cuda") else "cpu"
    return models.get(kind, models["cpu"])


def declare(terms: Sequence[tuple[Cost, float]], attempt: int = 1, safety_factor: float = 3.0,
            min_runtime_min: int = 10, min_mem_mb: int = 1000) -> tuple[int, int]:
    """(runtime in whole minutes, mem_mb) a job declares on its ``attempt``-th try: the summed
    seconds of its (cost, units) terms and their largest peak memory, times ``safety_factor`` and
    the attempt number, at least the floors (the runtime floor also grows with the attempt)."""
    for cost, units in terms:
        if not (isinstance(units, (int, float)) and math.isfinite(float(units)) and units >= 0):
            raise ValueError(f"{cost.unit}: job units must be a finite number >= 0, got {units!r}")
    if not (math.isfinite(float(safety_factor)) and safety_factor > 0):
        raise ValueError(f"resources.safety_factor must be > 0, got {safety_factor!r}")
    factor = float(safety_factor) * max(1, int(attempt))
    seconds = sum(cost.seconds(units) for cost, units in terms)
    megabytes = max((cost.megabytes(units) for cost, units in terms), default=0.0)
    runtime = max(int(min_runtime_min) * max(1, int(attempt)), math.ceil(factor * seconds / 60.0))
    mem = max(int(min_mem_mb), math.ceil(factor * megabytes))
    return int(runtime), int(mem)


# -- units from a job's input ---------------------------------------------------------------------
def file_megabytes(paths: Iterable[str | Path]) -> float:
    """Total size of the files [MB] (1 MB = 1e6 bytes); a missing file raises FileNotFoundError."""
    return sum(Path(p).stat().st_size for p in paths) / 1e6


def prepared_faces(prepared_dir: str | Path) -> int:
    """Faces of a ``prepare_object`` output's unit mesh (``prepare.json``'s ``num_faces``; 0 for a
    rejected object). A missing folder raises FileNotFoundError naming the folder."""
    prepared_dir = Path(prepared_dir)
    status = prepared_dir / "prepare.json"
    if not status.is_file():
        raise FileNotFoundError(2, "prepare_object output not there yet", str(prepared_dir))
    return int(json.loads(status.read_text()).get("num_faces") or 0)


def parquet_rows(path: str | Path) -> int:
    """Rows of a Parquet file (from its footer only). A missing file raises FileNotFoundError."""
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "input not there yet", str(path))
    return int(pq.read_metadata(path).num_rows)
