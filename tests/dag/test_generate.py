"""The generate stage and the release through the real Snakemake DAG: seed -> round 1 on a small
config, the dataset grows, raising the number of rounds plans only the new round (and what
aggregates it), the release verifies, a rebuild with other content under the same version fails."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import pyarrow.parquet as pq
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, ExecutionSettings, OutputSettings, ResourceSettings

REPO = Path(__file__).resolve().parents[2]


def _workflow(api, configfiles, workdir):
    return api.workflow(resource_settings=ResourceSettings(cores=2),
                        config_settings=ConfigSettings(configfiles=[Path(f) for f in configfiles]),
                        snakefile=REPO / "Snakefile", workdir=Path(workdir))


def _run(configfiles, workdir, targets):
    with SnakemakeApi(OutputSettings(quiet=None)) as api:
        dag = _workflow(api, configfiles, workdir).dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="local", execution_settings=ExecutionSettings(latency_wait=1))


def _planned(configfiles, workdir, targets):
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        dag = _workflow(api, configfiles, workdir).dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="dryrun")
        return sorted((job.rule.name, dict(job.wildcards).get("round")) for job in
                      dag.workflow_api._workflow.dag.needrun_jobs(exclude_finished=False))


def _overlay(tmp_path: Path, name: str, release: dict | None = None, **generate) -> Path:
    release = release or {}
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    cfg["objects"]["sources"] = [{"type": "procedural", "name": "proc", "count": 2, "families": ["box", "cylinder"]}]
    # enough seed grasps that some lift: the round needs successes to learn from
    cfg["grasp"].update(grasps_per_item=12, steps=150, annealing={"stepsize_period": 5, "annealing_period": 3})
    cfg["generate"] = {**cfg["generate"], **generate}
    cfg["release"] = {"root": str(tmp_path / "releases"), **release}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_one_round_grows_the_dataset_and_a_new_round_reruns_only_itself(tmp_path):
    ci = REPO / "config" / "ci.yaml"
    overlay = _overlay(tmp_path, "r1.yaml", rounds=1)
    _run([ci, overlay], tmp_path, ("generate", "release"))
    work = tmp_path / "work" / "generate"
    r0 = pq.read_table(work / "inspire" / "round-0" / "dataset.parquet")
    r1 = pq.read_table(work / "inspire" / "round-1" / "dataset.parquet")
    assert r0.num_rows > 0, "the seed stage produced no lift success to start from"
    assert r1.num_rows > r0.num_rows
    assert r1.slice(0, r0.num_rows).select(["demo_id"]).equals(r0.select(["demo_id"]))  # round 0 rows kept
    new = r1.slice(r0.num_rows)
    assert set(new.column("round").to_pylist()) == {1} and set(new.column("source").to_pylist()) == {"generated"}
    assert len(set(r1.column("demo_id").to_pylist())) == r1.num_rows
    proposals = json.loads((work / "inspire" / "round-1" / "r1-proposals.json").read_text())
    assert proposals["proposals"] == min(24, 10 * r0.num_rows)
    ckpt = work / "inspire" / "round-1" / "dexsimple.pt"
    assert ckpt.stat().st_size > 10_000 and (work / "inspire" / "round-1" / "training_curves.png").is_file()
    summary = json.loads((work / "summary.json").read_text())
    rows = {(r["hand"], r["round"]): r for r in summary["rounds"]}
    assert rows[("inspire", 0)]["size"] == r0.num_rows and rows[("inspire", 1)]["size"] == r1.num_rows
    assert (work / "summary.csv").read_text().startswith("hand,round,size")
    assert (work / "report" / "inspire" / "entropy.png").is_file()

    # the release: every accepted demonstration, checksums, counts, loadable
    from dexdata import load_release
    from dexdata.release import release_info, verify_release

    rel = tmp_path / "releases" / "dexdata-default" / "0.1.0"
    assert verify_release(rel) == []
    info = release_info(rel)
    assert info["counts"]["by_task_hand"]["lift/inspire"] == r1.num_rows
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    assert len(frame) == r1.num_rows and set(frame["split"]) <= {"train", "test"}
    assert frame["trajectory"].iloc[0].shape == (64,)  # 64 frames, each a fixed-size list
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert manifest["git"]["commit"] and manifest["inputs_sha256"] and manifest["code_sha256"]["model"]
    assert (rel / "README.md").read_text().startswith("---\nlicense:")
    # a corrupted copy does not verify
    bad = tmp_path / "bad"
    shutil.copytree(rel, bad)
    part = next((bad / "data" / "lift" / "inspire").glob("part-*.parquet"))
    part.write_bytes(part.read_bytes()[:-10] + b"0123456789")
    (bad / "data" / "lift" / "inspire" / "extra.parquet").write_bytes(b"x")
    problems = verify_release(bad)
    assert any("sha256 differs" in p for p in problems) and any("not listed" in p for p in problems)

    # nothing changed: nothing to do; R 1 -> 2: only round 2's jobs and the aggregations
    assert _planned([ci, overlay], tmp_path, ("generate", "release")) == []
    overlay2 = _overlay(tmp_path, "r2.yaml", rounds=2)
    planned = _planned([ci, overlay2], tmp_path, ("generate",))
    rules = {name for name, _ in planned}
    assert rules == {"train_dexsimple", "propose", "plan_generated", "simulate_generated", "merge_round",
                     "generate_summary", "generate"}
    assert {r for name, r in planned if name not in ("generate_summary", "generate")} == {"2"}

    # the same version with other content (one row per part file) fails and keeps the published one
    before = {p.relative_to(rel): p.read_bytes() for p in rel.rglob("*.parquet")}
    overlay3 = _overlay(tmp_path, "r1b.yaml", release={"rows_per_file": 1}, rounds=1)
    with pytest.raises(Exception):
        _run([ci, overlay3], tmp_path, ("release",))
    log = (tmp_path / "work" / "logs" / "release" / "release" / "dexdata-default-0.1.0.log").read_text()
    assert "already published with other content" in log and "bump release.version" in log
    assert {p.relative_to(rel): p.read_bytes() for p in rel.rglob("*.parquet")} == before
    # ... and a new version publishes next to it
    overlay4 = _overlay(tmp_path, "r1c.yaml", release={"rows_per_file": 1, "version": "0.2.0"}, rounds=1)
    _run([ci, overlay4], tmp_path, ("release",))
    assert verify_release(tmp_path / "releases" / "dexdata-default" / "0.2.0") == []
