"""``python -m dexdata.policy <step>`` imports only its step's stage module: the ``train`` job
(:mod:`dexdata.policy.stage`) and the ``report`` job (:mod:`dexdata.policy.report`, no torch
either) import no environment (ManiSkill, SAPIEN,
:mod:`dexdata.envs`), which the ``observations`` and ``evaluate`` jobs
(:mod:`dexdata.policy.stage_envs`) need. Each command runs for real in a subprocess, as a job
runs it, read with ``python -X importtime``, on inputs that do not exist: the command imports its
stage, then stops at the first file it reads (the import happens before, so the table is whole)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[3] / "src"
ENVS = {"mani_skill", "sapien", "gymnasium", "dexdata.envs", "dexdata.policy.stage_envs"}


def _imported(tmp_path: Path, *argv: str) -> tuple[set[str], str]:
    """(modules the command imported, its stderr) of ``python -X importtime -m dexdata.policy argv``."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-m", "dexdata.policy", *argv], cwd=tmp_path,
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(SRC)})
    assert res.returncode == 1, res.stderr[-3000:]  # it ran, up to the missing input
    return set(re.findall(r"^import time:\s+\d+ \|\s+\d+ \|\s+(\S+)$", res.stderr, flags=re.M)), res.stderr


@pytest.mark.parametrize("step", ["train", "report"])
def test_train_and_report_import_no_environment(tmp_path, step):
    missing = tmp_path / "missing.parquet"
    if step == "train":
        argv = ["train", "--observations", str(missing), "--release", str(tmp_path / "rel"), "--task", "lift",
                "--hand", "inspire", "--policy", "bc_pointnet", "--fraction", "1.0", "--network", "{}",
                "--train", "{}", "--seed", "0", "--threads", "1", "--out", str(tmp_path / "p.pt"),
                "--curves-csv", str(tmp_path / "c.csv"), "--curves-png", str(tmp_path / "c.png")]
        want = "observation table is missing"
    else:
        argv = ["report", "--episodes", str(missing), "--out", str(tmp_path / "r.parquet"), "--md",
                str(tmp_path / "r.md"), "--scaling-png", str(tmp_path / "s.png")]
        want = "benchmark episodes are missing"
    imported, err = _imported(tmp_path, *argv)
    assert want in err, err[-3000:]
    if step == "train":
        assert {"dexdata.policy.stage", "torch"} <= imported  # the step's own stage ran
    else:
        assert "dexdata.policy.report" in imported and "torch" not in imported  # the report needs no torch
    assert not imported & ENVS, sorted(imported & ENVS)


def test_evaluate_imports_the_environments(tmp_path):
    # the other side: the step that runs episodes loads the environments' stage (so the check above bites)
    argv = ["evaluate", "--model", str(tmp_path / "none.pt"), "--release", str(tmp_path / "rel"), "--task", "lift",
            "--hand", "inspire", "--splits", "train", "--episodes", "1", "--seed", "0", "--split-seed", "0",
            "--temporal-decay", "0.01", "--threads", "1", "--out", str(tmp_path / "e.parquet")]
    imported, _ = _imported(tmp_path, *argv)
    assert {"mani_skill", "dexdata.envs", "dexdata.policy.stage_envs"} <= imported
