"""The benchmark target (rules/benchmark.smk) in the real Snakemake DAG: what it plans, and that
it stays out of the default target."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import (ConfigSettings, DAGSettings, ExecutionSettings, OutputSettings,
                                      ResourceSettings)

REPO = Path(__file__).resolve().parents[2]
BENCH_RULES = {"benchmark_observations", "benchmark_train", "benchmark_evaluate", "benchmark_report", "benchmark"}


def _overlay(tmp_path: Path, kernel_cache: Path | None = None, **benchmark) -> Path:
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(kernel_cache or tmp_path / "work" / "cache")
    cfg["benchmark"].update(benchmark)
    path = tmp_path / "overlay.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _plan(overlay: Path, tmp_path: Path, targets=("benchmark",)):
    """(rule, wildcards) of every job a dry run of a fresh work folder plans."""
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        wf = api.workflow(resource_settings=ResourceSettings(cores=2),
                          config_settings=ConfigSettings(configfiles=[overlay]),
                          snakefile=REPO / "Snakefile", workdir=tmp_path)
        dag = wf.dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="dryrun")
        return [(j.rule.name, dict(j.wildcards_dict), j) for j in dag.workflow_api._workflow.dag.jobs]


def test_ci_benchmark_trains_both_policies_and_the_scaling_fractions(tmp_path):
    jobs = _plan(_overlay(tmp_path), tmp_path)
    names = [n for n, _, _ in jobs]
    assert "release" in names  # benchmark.release null: this config's release is built first
    runs = sorted((w["policy"], w["fraction"]) for n, w, _ in jobs if n == "benchmark_train")
    assert runs == [("bc_pointnet", "1.0"), ("dexsimple", "0.5"), ("dexsimple", "1.0")]
    assert sorted((w["policy"], w["fraction"]) for n, w, _ in jobs if n == "benchmark_evaluate") == runs
    assert [w for n, w, _ in jobs if n == "benchmark_observations"] == [{"task": "lift", "hand": "inspire"}]
    train = next(j for n, w, j in jobs
                 if n == "benchmark_train" and w["policy"] == "dexsimple" and w["fraction"] == "0.5")
    shell = train.shellcmd
    assert "python -m dexdata.policy train" in shell and "--fraction 0.5" in shell and "--policy dexsimple" in shell
    assert "--release" in shell and str(REPO / "data" / "releases" / "dexdata-ci" / "0.1.0") in shell
    # ci.yaml's benchmark.train.threads: one thread per training (two at once on 2 cores), not in --train
    assert train.threads == 1 and "--threads 1" in shell and "threads" not in train.params["train"]
    assert train.params["train"] == {"steps": 3, "batch_size": 8, "log_every": 1, "lr": 0.001, "weight_decay": 0.0001}
    report = next(j for n, _, j in jobs if n == "benchmark_report")
    assert sorted(Path(p).name for p in report.output) == ["results.md", "results.parquet", "scaling.png"]


def test_the_default_target_plans_no_benchmark_job(tmp_path):
    names = {n for n, _, _ in _plan(_overlay(tmp_path), tmp_path, targets=("all",))}
    assert "release" in names and not names & BENCH_RULES


def test_a_named_release_is_used_as_it_is(tmp_path):
    rel = tmp_path / "rel"
    (rel / "meta").mkdir(parents=True)
    (rel / "meta" / "manifest.json").write_text(json.dumps({"content_sha256": "0" * 64}))
    jobs = _plan(_overlay(tmp_path, release=str(rel), hands=["inspire"], tasks=["lift", "articulation"]), tmp_path)
    assert {n for n, _, _ in jobs} == BENCH_RULES  # nothing of the engine runs
    assert sorted(w["task"] for n, w, _ in jobs if n == "benchmark_observations") == ["articulation", "lift"]


def test_a_named_folder_that_is_no_release_stops_the_plan(tmp_path):
    with pytest.raises(Exception) as e:
        _plan(_overlay(tmp_path, release=str(tmp_path / "nothing")), tmp_path)
    assert "is not a dexdata release (no meta/manifest.json)" in str(e.value) + repr(e.value.__cause__)


@pytest.mark.physics
def test_real_run_on_a_small_release_writes_the_results(lift_release, tmp_path, dag_kernel_cache):
    """The target for real on the envs' small release (3 filter-labelled Inspire lifts, the session
    fixture): the CI settings, a named release, two splits: observations, three trainings, three
    evaluations, the report. In the default suite: ~60 s on 2 cores (docs/benchmarks.md); the
    trainings at one thread each (ci.yaml's ``benchmark.train.threads: 1``), so two run at once."""
    overlay = _overlay(tmp_path, kernel_cache=dag_kernel_cache, release=str(lift_release["release"]),
                       splits=["train", "test_unseen"])
    with SnakemakeApi(OutputSettings(quiet=None)) as api:
        wf = api.workflow(resource_settings=ResourceSettings(cores=2),
                          config_settings=ConfigSettings(configfiles=[overlay]),
                          snakefile=REPO / "Snakefile", workdir=tmp_path)
        wf.dag(DAGSettings(targets={"benchmark"})).execute_workflow(
            executor="local", execution_settings=ExecutionSettings(latency_wait=1))
    bench = tmp_path / "work" / "benchmark"
    rows = pq.read_table(bench / "results.parquet").to_pylist()
    assert sorted((r["policy"], r["fraction"], r["split"]) for r in rows) == [
        ("bc_pointnet", 1.0, "test_unseen"), ("bc_pointnet", 1.0, "train"), ("dexsimple", 0.5, "test_unseen"),
        ("dexsimple", 0.5, "train"), ("dexsimple", 1.0, "test_unseen"), ("dexsimple", 1.0, "train")]
    assert all(r["episodes"] == 1 and r["train_steps"] == 3 for r in rows)
    assert {r["release_sha256"] for r in rows} == {json.loads(
        (lift_release["release"] / "meta" / "manifest.json").read_text())["content_sha256"]}
    md = (bench / "results.md").read_text()
    assert "| lift | inspire | dexsimple | train |" in md and "| lift | inspire | bc_pointnet | 2 |" in md
    assert (bench / "scaling.png").read_bytes()[:4] == b"\x89PNG"
    for policy, fraction in (("bc_pointnet", "1.0"), ("dexsimple", "0.5"), ("dexsimple", "1.0")):
        run = bench / "lift" / "inspire" / policy / f"data-{fraction}"
        assert (run / "training_curves.png").read_bytes()[:4] == b"\x89PNG"
        curves = (run / "training_curves.csv").read_text().splitlines()
        assert curves[0].startswith("step,") and [c.split(",")[0] for c in curves[1:]] == ["0", "1", "2"]
