"""Job cost models (dexdata.resources): what a heavy job declares grows with its input, its
attempt and the safety factor, never below the floors; units come from real input files."""

from __future__ import annotations

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dexdata.resources import (
    COSTS,
    ENGINE_ROLLOUT_COST,
    Cost,
    cost_of,
    declare,
    engine_rollouts,
    file_megabytes,
    parquet_rows,
    prepared_faces,
)


def test_declared_runtime_and_memory_grow_with_the_input_and_the_attempt():
    coacd = cost_of("decompose_object")
    small, large = declare([(coacd, 100)]), declare([(coacd, 20000)])
    assert small == (10, 1203)  # the 10-min floor; 3 x (400 + 0.01 x 100) MB
    assert large[0] > small[0] and large[1] > small[1]
    assert large[0] >= 3 * coacd.seconds(20000) / 60  # the safety factor is applied
    retry = declare([(coacd, 20000)], attempt=2)
    assert retry[0] >= 2 * large[0] - 1 and retry[1] >= 2 * large[1] - 1
    assert declare([(coacd, 100)], attempt=3)[0] == 30  # the floor grows with the attempt too


def test_terms_add_their_seconds_and_take_the_largest_memory():
    a, b = Cost("a", 60.0, 1.0, 500.0), Cost("b", 0.0, 2.0, 100.0, 1.0)
    runtime, mem = declare([(a, 120), (b, 600)], safety_factor=1.0, min_runtime_min=1, min_mem_mb=1)
    assert runtime == 23  # (60 + 120 + 1200) s = 23 min
    assert mem == 700  # max(500, 100 + 600)


def test_bad_units_and_settings_are_errors():
    coacd = cost_of("decompose_object")
    for bad in (float("nan"), -1, float("inf"), "12"):
        with pytest.raises(ValueError, match="units must be a finite number"):
            declare([(coacd, bad)])
    with pytest.raises(ValueError, match="safety_factor"):
        declare([(coacd, 1)], safety_factor=0)
    with pytest.raises(KeyError, match="no cost model for rule 'nope'"):
        cost_of("nope")


def test_cuda_has_its_own_seed_model_and_falls_back_to_cpu():
    assert cost_of("seed_grasps", "cuda:3") is COSTS["seed_grasps"]["cuda"]
    assert cost_of("seed_grasps", "cuda").per_unit_s < cost_of("seed_grasps", "cpu").per_unit_s
    assert cost_of("simulate_lift", "cuda") is COSTS["simulate_lift"]["cpu"]


def test_units_from_real_files(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"x" * 1_500_000)
    assert file_megabytes([tmp_path / "a.bin"]) == pytest.approx(1.5)
    assert file_megabytes([]) == 0.0
    prepared = tmp_path / "prepared"
    with pytest.raises(FileNotFoundError) as e:
        prepared_faces(prepared)
    assert e.value.filename == str(prepared)  # names the declared input: Snakemake evaluates again later
    prepared.mkdir()
    (prepared / "prepare.json").write_text(json.dumps({"status": "ok", "num_faces": 1234}))
    assert prepared_faces(prepared) == 1234
    (prepared / "prepare.json").write_text(json.dumps({"status": "rejected"}))
    assert prepared_faces(prepared) == 0
    path = tmp_path / "t.parquet"
    with pytest.raises(FileNotFoundError):
        parquet_rows(path)
    pq.write_table(pa.table({"x": list(range(17))}), path)
    assert parquet_rows(path) == 17


def test_simulate_jobs_pay_for_every_engine():
    """simulate.require: each row is rolled out once per engine, MuJoCo at its measured multiple of
    SAPIEN's time; the default (sapien alone) declares what it did before."""
    assert engine_rollouts(40, ["sapien"]) == 40.0
    assert engine_rollouts(40, ["sapien", "mujoco", "mujoco"]) == 40 * (1.0 + ENGINE_ROLLOUT_COST["mujoco"])
    assert engine_rollouts(40, ["sapien", "somefuture"]) == 40 * (1.0 + max(ENGINE_ROLLOUT_COST.values()))
    sim = cost_of("simulate_lift")
    one = declare([(sim, engine_rollouts(400, ["sapien"]))])
    both = declare([(sim, engine_rollouts(400, ["sapien", "mujoco"]))])
    assert one == declare([(sim, 400)]) and both[0] > 5 * one[0]
    with pytest.raises(ValueError, match="at least one engine"):
        engine_rollouts(1, [])
