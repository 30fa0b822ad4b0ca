"""The Snakefile's start (issue #13): an invalid hand, a duplicate YAML key or a YAML syntax error stops
`snakemake` before any job, with the file, the element or line and the reason; with
``hands.on_invalid: skip`` the other hands are planned and the skipped one is the index's reject row;
a failed job's reason (not only its log's path) is in Snakemake's output (the ``onerror`` handler)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, OutputSettings, ResourceSettings

REPO = Path(__file__).resolve().parents[2]
CI = REPO / "config" / "ci.yaml"
sys.path.insert(0, str(REPO / "tests" / "unit" / "hands"))
from test_validate import toy_entry, toy_hand  # noqa: E402 - the broken hands of the unit tests


def _snakemake(tmp_path: Path, *args: str, snakefile: Path = REPO / "Snakefile") -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(snakefile), "--directory", str(tmp_path),
           "--cores", "1", *args]
    return subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=env)


def _overlay(tmp_path: Path, data: dict, name: str = "o.yaml") -> Path:
    p = tmp_path / name
    base = {"workdir": str(tmp_path / "work"), "kernel_cache": str(tmp_path / "cache")}
    p.write_text(yaml.safe_dump({**base, **data}))
    return p


def test_an_invalid_hand_stops_the_start_with_its_reason(tmp_path):
    urdf = toy_hand(tmp_path / "hand", "joint loop")
    o = _overlay(tmp_path, {"hands": {"build": ["inspire", "toy"], "registry": {"toy": toy_entry(urdf)}}})
    res = _snakemake(tmp_path, "-n", "--configfile", str(CI), str(o))
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert "hands.build: hand 'toy' cannot be built" in out and str(urdf) in out
    assert "joints 'j1' -> 'j2' -> 'j3' form a loop" in out, out
    assert "Building DAG of jobs" not in out and "rule hand_model" not in out


def test_on_invalid_skip_plans_the_other_hands_and_records_the_reject(tmp_path):
    urdf = toy_hand(tmp_path / "hand", "negative mass")
    o = _overlay(tmp_path, {"hands": {"build": ["inspire", "toy"], "on_invalid": "skip",
                                      "registry": {"toy": toy_entry(urdf)}}})
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        wf = api.workflow(resource_settings=ResourceSettings(cores=1),
                          config_settings=ConfigSettings(configfiles=[CI, o]),
                          snakefile=REPO / "Snakefile", workdir=tmp_path)
        dag = wf.dag(DAGSettings(targets={"assets"}))
        dag.execute_workflow(executor="dryrun")
        jobs = list(dag.workflow_api._workflow.dag.jobs)
    models = sorted(j.wildcards_dict["hand"] for j in jobs if j.rule.name == "hand_model")
    assert models == ["inspire"]
    (index,) = [j for j in jobs if j.rule.name == "index_hands"]
    assert index.params.hands == ["inspire"]
    assert list(index.params.rejected) == ["toy"]
    assert "link 'f1': negative mass -0.05 kg" in index.params.rejected["toy"]["reason"]
    assert str(tmp_path / "work" / "assets" / "hand_rejects.parquet") in {str(f) for f in index.output}


def test_a_duplicate_key_in_an_overlay_stops_the_start(tmp_path):
    o = tmp_path / "dup.yaml"
    o.write_text(f"workdir: {tmp_path / 'work'}\nhands:\n  build: [inspire]\n  build: [shadow]\n")
    res = _snakemake(tmp_path, "-n", "--configfile", str(CI), str(o))
    out = res.stdout + res.stderr
    assert res.returncode != 0 and f"{o}:4:3: duplicate key 'build' (first at line 3)" in out, out
    assert "Building DAG of jobs" not in out


def test_a_syntax_error_in_the_workflows_config_names_file_and_line(tmp_path):
    """The Snakefile's own configfile (a copy of the workflow, whose config/config.yaml is broken)."""
    wf = tmp_path / "wf"
    wf.mkdir()
    for item in ("Snakefile", "rules", "config", "report"):
        src = REPO / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, wf / item)
    config = wf / "config" / "config.yaml"
    lines = config.read_text().splitlines()
    lines[1] = "broken: a: b"  # line 2
    config.write_text("\n".join(lines) + "\n")
    res = _snakemake(tmp_path, "-n", snakefile=wf / "Snakefile")
    out = res.stdout + res.stderr
    assert res.returncode != 0 and f"{config}:2:10: not valid YAML: mapping values are not allowed here" in out, out


def test_a_failed_jobs_reason_is_in_snakemakes_output(tmp_path):
    """index_hands over hand folders without their files fails: the onerror handler prints the
    exception from the job's log, under the rule's name."""
    o = _overlay(tmp_path, {})
    work = tmp_path / "work"
    for step in ("model", "spheres", "contacts"):
        (work / "assets" / "hands" / "inspire" / step).mkdir(parents=True)
    res = _snakemake(tmp_path, str(work / "assets" / "hands.parquet"), "--allowed-rules", "index_hands",
                     "--configfile", str(CI), str(o))
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert "dexdata: failed job index_hands: FileNotFoundError" in out and "model.json" in out, out


def test_an_unknown_or_unfit_engine_in_require_stops_the_start(tmp_path):
    """simulate.require at the Snakefile's start, as `dexdata config check` refuses it (one check_config)."""
    bad = _overlay(tmp_path, {"simulate": {"require": ["bullet"]}})
    res = _snakemake(tmp_path, "-n", "--configfile", str(CI), str(bad))
    out = res.stdout + res.stderr
    assert res.returncode != 0 and "simulate.require.0: 'bullet' is not one of ['mjwarp', 'mujoco', 'sapien']" in out, out
    assert "Building DAG of jobs" not in out
