"""A real SLURM run (issue #16): a single-node SLURM cluster on this machine (.ci/slurm.sh: MUNGE,
slurmctld, slurmd), the smoke config (config/ci.yaml with config/slurm-smoke.yaml: every rule kind
of the release, each once) submitted through config/profiles/slurm, every job that is not a local
rule run by sbatch; the release verifies and has the content digest of the same config built
locally (the session's ``smoke_build``, tests/dag/conftest.py), and both hold the same lift and
articulation demonstrations, row for row. Skipped only where SLURM and MUNGE are not installed or
slurmd cannot run (not root): environments/install.sh installs them as root on Debian/Ubuntu."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
from pathlib import Path

import pyarrow as pa
import pytest

import dexdata
from dexdata.release import release_info, release_manifest, verify_release
from smoke import TASKS, demonstrations, smoke_run, snakemake

REPO = Path(__file__).resolve().parents[2]
TOOLS = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo")
MISSING = [t for t in TOOLS if shutil.which(t) is None]

pytestmark = [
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


def _planned(out: str) -> dict[str, int]:
    """rule -> jobs, from the 'Job stats' table of a run's output."""
    counts, table = {}, out.split("Job stats:", 1)[1].splitlines()
    for line in table[3:]:
        name, _, n = line.rpartition(" ")
        if not line.strip() or name.strip() == "total":
            break
        counts[name.strip()] = int(n)
    return counts


def _slurm_jobs(env: dict) -> dict[str, tuple[str, str]]:
    """SLURM job id -> (state, comment) of every job slurmctld knows (MinJobAge keeps finished ones
    an hour; no slurmdbd here). The executor's comment is ``rule_<rule>_wildcards_<values>``."""
    out = subprocess.run(["squeue", "--states=all", "--noheader", "--format=%i|%T|%k"], env=env,
                         capture_output=True, text=True, check=True).stdout
    return {i: (state, comment) for i, state, comment in (line.split("|", 2) for line in out.splitlines())}


def test_the_smoke_config_through_the_slurm_profile_matches_the_local_build(smoke_build, slurm, tmp_path):
    # the local build's warp kernel cache: compiled kernels are no content of the release, and the
    # SLURM jobs then load them instead of compiling each (docs/decisions.md)
    run = smoke_run(tmp_path / "slurm", kernel_cache=smoke_build.kernel_cache)
    out = snakemake(run, "--profile", str(REPO / "config" / "profiles" / "slurm"),
                    # no slurmdbd here: job states from slurmctld (squeue; MinJobAge keeps them an hour)
                    "--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "1",
                    "--slurm-keep-successful-logs",  # the SLURM logs: proof that sbatch ran each job
                    env=slurm)
    planned = _planned(out)
    # the jobs the executor ran itself, not through sbatch ("localrule <name>:" in its output): the
    # target rule and release_config, which writes the resolved config
    local_rules = set(re.findall(r"^localrule (\w+):", out, flags=re.M))
    assert local_rules == {"all", "release_config"}, local_rules
    submitted = {rule: n for rule, n in planned.items() if rule not in local_rules}
    # every rule kind of the release, each once
    assert set(submitted) >= {"prepare_object", "decompose_object", "sample_object_points", "check_object_poses",
                              "index_objects", "hand_model", "fit_hand_spheres", "find_hand_contacts",
                              "index_hands", "make_articulated", "seed_grasps", "seed_articulation",
                              "plan_trajectories", "plan_articulation", "simulate_lift", "simulate_articulation",
                              "seed_dataset", "arti_seed_dataset", "release"}, submitted
    # every submitted job ran under sbatch: one SLURM log per job (the plugin's --output, named by the
    # SLURM job id), and slurmctld knows each of those jobs, by its rule, as completed
    logs = sorted((run.run_dir / ".snakemake" / "slurm_logs").rglob("*.log"))
    jobs = _slurm_jobs(slurm)
    by_rule: dict[str, int] = {}
    for log in logs:
        rule = log.relative_to(run.run_dir / ".snakemake" / "slurm_logs").parts[0].removeprefix("rule_")
        by_rule[rule] = by_rule.get(rule, 0) + 1
        state, comment = jobs[log.stem]
        assert state == "COMPLETED" and comment.split("_wildcards_")[0] == f"rule_{rule}", (log, state, comment)
    assert by_rule == submitted, (by_rule, submitted)
    assert len(jobs) == sum(submitted.values()), jobs  # nothing else was submitted (no retry, no failure)
    # the release verifies and holds what the same config built locally holds (the session's
    # smoke_build): the content digests of the two manifests and of the two release jobs' receipts
    assert verify_release(run.release) == [] and verify_release(smoke_build.release) == []
    digests = [release_manifest(r.release)["content_sha256"] for r in (run, smoke_build)]
    receipts = [json.loads(r.receipt.read_text())["content_sha256"] for r in (run, smoke_build)]
    assert digests[0] == digests[1] == receipts[0] == receipts[1], (digests, receipts)
    assert release_info(run.release)["counts"] == release_info(smoke_build.release)["counts"]
    # both hold demonstrations of every task (the count per task from the release's meta), the
    # same rows, read through the verifying reader, value for value
    counts = [demonstrations(r) for r in (run, smoke_build)]
    assert counts[0] == counts[1] and all(counts[0].values()), counts
    for task in TASKS:
        a, b = (dexdata.load_release(r.release, task=task).to_table().sort_by("demo_id") for r in (run, smoke_build))
        assert a.num_rows == counts[0][task] and _arrow_bytes(a) == _arrow_bytes(b), task
    # the assets the SLURM jobs derived (meshes, CoACD parts, point clouds, stable poses, spheres,
    # contacts, tables: the manifest's inputs_sha256) are the local build's, byte for byte; only
    # the stage reports' measured wall seconds may differ
    inputs = [release_manifest(r.release)["inputs_sha256"] for r in (run, smoke_build)]
    assert sorted(inputs[0]) == sorted(inputs[1]) and len(inputs[0]) >= 30, inputs
    differ = [name for name in inputs[0] if inputs[0][name] != inputs[1][name]]
    assert all(name.endswith(".json") for name in differ), differ
    for name in differ:
        a, b = (_without_seconds(json.loads((r.work / name).read_text())) for r in (run, smoke_build))
        assert a == b, name


def _arrow_bytes(table) -> bytes:
    """A table's Arrow IPC stream (one chunk per column): equal bytes, equal values bit for bit.
    ``Table.equals`` calls a NaN unequal to itself, and a release's rows hold NaN where a column is
    not its task's (a lift's ``opening``, an articulation's ``lift_height_m``)."""
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table.combine_chunks())
    return sink.getvalue().to_pybytes()


def _without_seconds(value):
    """A JSON value with every ``seconds`` key (a measured wall time) left out, at any depth."""
    if isinstance(value, dict):
        return {k: _without_seconds(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [_without_seconds(v) for v in value]
    return value
