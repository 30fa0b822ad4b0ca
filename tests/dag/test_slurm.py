"""A real SLURM run (issue #16): a single-node SLURM cluster on this machine (.ci/slurm.sh: MUNGE,
slurmctld, slurmd), the CI config submitted through config/profiles/slurm, every job that is not a
local rule run by sbatch; the release verifies and has the content digest of the same config run
locally. Skipped only where SLURM and MUNGE are not installed or slurmd cannot run (not root):
environments/install.sh installs them as root on Debian/Ubuntu."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dexdata.release import verify_release

REPO = Path(__file__).resolve().parents[2]
CI = REPO / "config" / "ci.yaml"
TOOLS = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo")
MISSING = [t for t in TOOLS if shutil.which(t) is None]

pytestmark = [
    # two builds of the CI config (SLURM, then local): ~30 + ~18 min on a loaded 2-core machine, more
    # than the whole default suite; `python -m pytest -m slow tests/dag/test_slurm.py` runs it
    pytest.mark.slow,
    pytest.mark.skipif(bool(MISSING), reason=f"SLURM/MUNGE not installed ({', '.join(MISSING)} missing): "
                                             "as root, `bash environments/install.sh` apt-gets slurm-wlm and munge"),
    pytest.mark.skipif(os.geteuid() != 0, reason="slurmd of the single-node cluster needs root"),
]


def _free_port_pair() -> int:
    """A port p with p and p + 1 free (slurmctld, slurmd)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port < 65000:
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
            return port
    raise RuntimeError("no free pair of ports for slurmctld and slurmd")


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """The environment of a started single-node cluster (SLURM_CONF set); stopped afterwards."""
    folder = tmp_path_factory.mktemp("slurm")
    env = {**os.environ, "DEXDATA_SLURM_PORT": str(_free_port_pair()), "DEXDATA_SLURM_CPUS": "2"}
    res = subprocess.run(["bash", str(REPO / ".ci" / "slurm.sh"), "start", str(folder)], env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    # the cluster's client commands first on PATH: a job's own srun finds the config through them
    env.update(SLURM_CONF=str(folder / "slurm.conf"), PATH=f"{folder / 'bin'}{os.pathsep}{env['PATH']}")
    yield env
    subprocess.run(["bash", str(REPO / ".ci" / "slurm.sh"), "stop", str(folder)], env=env, check=False)


def _overlay(tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"workdir": str(tmp_path / name / "work"),
                                    "kernel_cache": str(tmp_path / name / "work" / "cache"),
                                    "release": {"root": str(tmp_path / name / "releases")}}))
    return path


def _snakemake(tmp_path: Path, name: str, env: dict, *args: str) -> str:
    run_dir = tmp_path / name
    run_dir.mkdir(exist_ok=True)
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(REPO / "Snakefile"), "--directory", str(run_dir),
           "--configfile", str(CI), str(_overlay(tmp_path, name)), *args]
    res = subprocess.run(cmd, cwd=run_dir, env=env, capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-6000:]
    return out


def _release(tmp_path: Path, name: str) -> Path:
    ci = yaml.safe_load(CI.read_text())["release"]
    return tmp_path / name / "releases" / ci["name"] / "0.1.0"


def _planned(out: str) -> dict[str, int]:
    """rule -> jobs, from the 'Job stats' table of a run's output."""
    counts, table = {}, out.split("Job stats:", 1)[1].splitlines()
    for line in table[3:]:
        name, _, n = line.rpartition(" ")
        if not line.strip() or name.strip() == "total":
            break
        counts[name.strip()] = int(n)
    return counts


def test_the_ci_config_through_the_slurm_profile_matches_the_local_run(slurm, tmp_path):
    out = _snakemake(tmp_path, "slurm", slurm, "--profile", str(REPO / "config" / "profiles" / "slurm"),
                     # no slurmdbd here: job states from slurmctld (squeue; MinJobAge keeps them an hour)
                     "--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "2",
                     "--slurm-keep-successful-logs")  # the SLURM logs: proof that sbatch ran each job
    planned = _planned(out)
    local_rules = {"all", "release_config"}  # the target rule and the local rule that writes a file
    submitted = {rule: n for rule, n in planned.items() if rule not in local_rules}
    assert sum(submitted.values()) >= 30 and {"seed_grasps", "simulate_lift", "train_dexsimple", "release"} <= set(
        submitted)
    # every submitted job ran under sbatch: one SLURM log per job (the plugin's --output), and SLURM
    # knows each of them as completed
    logs = sorted((tmp_path / "slurm" / ".snakemake" / "slurm_logs").rglob("*.log"))
    by_rule: dict[str, int] = {}
    for log in logs:
        rule = log.relative_to(tmp_path / "slurm" / ".snakemake" / "slurm_logs").parts[0].removeprefix("rule_")
        by_rule[rule] = by_rule.get(rule, 0) + 1
    assert by_rule == submitted, (by_rule, submitted)
    states = subprocess.run(["squeue", "--states=all", "--noheader", "--format=%T"], env=slurm,
                            capture_output=True, text=True, check=True).stdout.split()
    assert states.count("COMPLETED") >= sum(submitted.values()) and "FAILED" not in states, states
    rel = _release(tmp_path, "slurm")
    assert verify_release(rel) == []
    # the same config run locally publishes the same content
    _snakemake(tmp_path, "local", {k: v for k, v in slurm.items() if k != "SLURM_CONF"}, "--cores", "2")
    local = _release(tmp_path, "local")
    assert verify_release(local) == []
    digests = [json.loads((r / "meta" / "manifest.json").read_text())["content_sha256"] for r in (rel, local)]
    assert digests[0] == digests[1]
    receipts = [json.loads((tmp_path / n / "work" / "release" / rel.parent.name / "0.1.0.json").read_text())
                for n in ("slurm", "local")]
    assert receipts[0]["content_sha256"] == receipts[1]["content_sha256"] == digests[0]
