"""Issue #15 item 3's measurement kit on the session's smoke build (``smoke_build``, a real
``snakemake --cores 2`` of the smoke config): the release's manifest says what its device jobs ran
on (here: the CPU), and ``benchmarks/gpu_dag_run.sh`` runs Snakemake with the sampler and writes the
per-stage report (``benchmarks/dag_run_report.py``), its GPU columns from a stand-in ``nvidia-smi``
on PATH (no GPU here), absent without one; a run stopped at ``T_DAG`` resumes."""

from __future__ import annotations

import calendar
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pyarrow.parquet as pq

from dexdata import paths
from dexdata.release import release_info, release_manifest
from smoke import REPO, SmokeRun, smoke_run

WRAPPER = REPO / "benchmarks" / "gpu_dag_run.sh"
UTIL_PCT, MEM_MIB = 37, 4321  # what the stand-in nvidia-smi reports, every sample
IST, IST_OFFSET_S = "IST-5:30", 19800  # a POSIX TZ of UTC+5:30 (the GPU run's local time)

# a stand-in nvidia-smi: the query loop (one line per -lms interval, nvidia-smi's timestamp format
# in local time, GPU 0 at UTIL_PCT % and MEM_MIB MiB) until killed; plain, its header
STAND_IN = textwrap.dedent(f"""\
    #!{sys.executable}
    import sys, time
    if not any(a.startswith("--query-gpu") for a in sys.argv[1:]):
        print("| NVIDIA-SMI 550.54.15   Driver Version: 550.54.15   CUDA Version: 12.4 |")
        sys.exit(0)
    ms = int(next(a.split("=")[1] for a in sys.argv if a.startswith("-lms=")))
    while True:
        now = time.time()
        stamp = time.strftime("%Y/%m/%d %H:%M:%S", time.localtime(now)) + f".{{int(now % 1 * 1000):03d}}"
        print(f"{{stamp}}, 0, {UTIL_PCT}, {MEM_MIB}", flush=True)
        time.sleep(ms / 1000)
""")

# the rules of the release's stages that lease a device (dexdata.devices), and those the smoke config runs
DEVICE_RULES = {("seed", "seed_grasps"), ("trajectories", "plan_trajectories"), ("simulate", "simulate_lift"),
                ("articulation", "seed_articulation"), ("articulation", "plan_articulation"),
                ("articulation", "simulate_articulation"), ("generate", "train_dexsimple"), ("generate", "propose"),
                ("generate", "plan_generated"), ("generate", "simulate_generated"),
                ("generate", "train_articulation"), ("generate", "propose_articulation"),
                ("generate", "plan_articulation_generated"), ("generate", "simulate_articulation_generated")}
SMOKE_DEVICE_RULES = {("seed", "seed_grasps"), ("trajectories", "plan_trajectories"), ("simulate", "simulate_lift"),
                      ("articulation", "seed_articulation"), ("articulation", "plan_articulation"),
                      ("articulation", "simulate_articulation")}
FORCED = ("seed_summary", "simulate_summary")  # cheap jobs the report's runs redo while sampled


def test_the_smoke_release_records_the_cpu_its_device_jobs_ran_on(smoke_build):
    compute = release_manifest(smoke_build.release)["compute"]
    logs = smoke_build.work / "logs"
    assert SMOKE_DEVICE_RULES <= {(e["stage"], e["rule"]) for e in compute} <= DEVICE_RULES, compute
    for e in compute:
        assert (e["device"], e["kind"]) == ("cpu", "cpu") and set(e) == {"stage", "rule", "jobs", "device", "kind"}
        assert e["jobs"] == len(list((logs / e["stage"] / e["rule"]).rglob("*.log"))), e


def _copy(build: SmokeRun, to: Path) -> SmokeRun:
    """The built run in a folder of its own (mtimes kept: nothing is stale in it), with the build's
    kernel cache (the session's, outside the work folder: a rerun job loads its kernels)."""
    run = smoke_run(to, kernel_cache=build.kernel_cache)
    shutil.copytree(build.work, run.work, symlinks=True)
    shutil.copytree(build.run_dir / "releases", to / "releases", symlinks=True)
    return run


def _wrapper(run: SmokeRun, out: Path, path: str, targets: list[Path], *extra: str,
             **env: str) -> subprocess.CompletedProcess:
    """``gpu_dag_run.sh <targets> <extra> --cores 2 ... --configfile <the run's>`` with ``PATH`` and ``env``."""
    args = [*map(str, targets), *extra, "--cores", "2", "--directory", str(run.run_dir), "--rerun-triggers", "mtime",
            "--configfile", *map(str, run.configfiles)]
    environ = {**os.environ, "OUT": str(out), "PATH": path, "PYTHON": sys.executable, "DAG_SAMPLE_MS": "100",
               "PYTHONPATH": os.pathsep.join(p for p in sys.path if p), **env}
    return subprocess.run(["bash", str(WRAPPER), *args], cwd=REPO, env=environ, capture_output=True, text=True,
                          timeout=900)


def _summaries(run: SmokeRun) -> list[Path]:
    return [run.work / paths.SEED_SUMMARY, run.work / paths.SIM_SUMMARY]


def _log_windows(run: SmokeRun, rule: str, utc_offset_s: int) -> list[tuple[float, float]]:
    """(start, end) of the rule's jobs in Snakemake's own logs of the run: the ``[date]`` line above
    ``localrule <rule>:`` and above ``Finished jobid: <id> (Rule: <rule>)`` (local time of a
    Snakemake run at ``utc_offset_s``; second resolution)."""
    out = []
    for log in sorted((run.run_dir / ".snakemake" / "log").glob("*.snakemake.log")):
        lines, stamp, start = log.read_text().splitlines(), None, None
        for line in lines:
            if line.startswith("[") and line.endswith("]"):
                stamp = calendar.timegm(time.strptime(line[1:-1], "%a %b %d %H:%M:%S %Y")) - utc_offset_s
            elif line.strip() in (f"localrule {rule}:", f"rule {rule}:"):
                start = stamp
            elif line.startswith("Finished jobid") and f"(Rule: {rule})" in line and start is not None:
                out.append((start, stamp))
                start = None
    return out


def test_the_run_report_joins_stand_in_gpu_samples_with_the_jobs_and_marks_a_missing_gpu_absent(
        smoke_build, tmp_path):
    run = _copy(smoke_build, tmp_path / "run")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "nvidia-smi").write_text(STAND_IN)
    (bin_dir / "nvidia-smi").chmod(0o755)
    path = os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin", "/bin"])

    # no nvidia-smi: the GPU columns are absent, not zero
    res = _wrapper(run, tmp_path / "out-cpu", path, _summaries(run), "--forcerun", *FORCED,
                   DAG_NVIDIA_SMI="nvidia-smi-not-here")
    assert res.returncode == 0, res.stderr[-4000:]
    cpu = json.loads((tmp_path / "out-cpu" / "report.json").read_text())
    assert not cpu["gpu_sampled"] and not (tmp_path / "out-cpu" / "gpu.csv").exists()
    assert all(r["gpu_busy_pct"] == r["gpu_mem_peak_mib"] == "absent" for r in cpu["rules"])
    assert "| absent | absent |" in (tmp_path / "out-cpu" / "report.md").read_text()

    # the stand-in on PATH: the forced jobs' GPU columns are its numbers; jobs of the earlier build
    # ran before any sample ('-'). In a time zone of UTC+5:30: nvidia-smi's timestamps are local time
    res = _wrapper(run, tmp_path / "out-gpu", f"{bin_dir}{os.pathsep}{path}", _summaries(run), "--forcerun", *FORCED,
                   TZ=IST)
    assert res.returncode == 0, res.stderr[-4000:]
    out = tmp_path / "out-gpu"
    report = json.loads((out / "report.json").read_text())
    text = (out / "report.md").read_text()
    assert json.loads((out / "sampler.jsonl").read_text().splitlines()[-1])["utc_offset_s"] == IST_OFFSET_S
    assert report["gpu_sampled"] and (out / "gpu.csv").stat().st_size and (out / "host.csv").stat().st_size
    assert text.startswith("Machine: ") and "GPU samples: " in text
    rows = {r["rule"]: r for r in report["rules"]}
    bench = run.work / "benchmarks"
    tsvs = {d.name: len(list(d.rglob("*.tsv"))) for d in bench.glob("*/*") if d.is_dir()}
    assert {k: r["jobs"] for k, r in rows.items()} == {k: n for k, n in tsvs.items() if n}
    for rule in FORCED:
        r = rows[rule]
        assert r["gpu_samples"] > 0 and r["gpu_busy_pct"] == UTIL_PCT and r["gpu_mem_peak_mib"] == MEM_MIB, r
        # a job shorter than Snakemake's first memory poll has max_rss 0: a number, not a peak
        assert isinstance(r["host_mem_peak_mib"], float) and r["rss_peak_mb"] >= 0 and r["device"] == ""
        # the benchmark file's window [mtime - s, mtime] is the job's in Snakemake's own log
        tsv = bench / r["stage"] / rule / "all.tsv"
        end = tsv.stat().st_mtime
        log_start, log_end = _log_windows(run, rule, IST_OFFSET_S)[-1]
        assert abs(end - log_end) <= 3 and abs(end - r["wall_s"] - log_start) <= 3, (rule, end, r, log_start, log_end)
    for rule in ("seed_grasps", "simulate_lift", "release"):
        assert rows[rule]["gpu_busy_pct"] == rows[rule]["gpu_mem_peak_mib"] == "-", rows[rule]
    assert rows["seed_grasps"]["device"] == "cpu"
    # demonstrations: the rows of the rules' outputs
    seeds = sum(pq.ParquetFile(f).metadata.num_rows for f in run.work.glob("seed/*/shard-*.parquet"))
    lifted = sum(sum(pq.read_table(f).column("success").to_pylist()) for f in run.work.glob("simulate/*/shard-*.parquet"))
    released = release_info(smoke_build.release)["counts"]["total"]
    assert (rows["seed_grasps"]["demos"], rows["simulate_lift"]["demos"], rows["release"]["demos"]) == (
        seeds, lifted, released)
    assert seeds > 0 and released > 0


def test_a_run_stopped_at_t_dag_resumes_with_the_same_command(smoke_build, tmp_path):
    """T_DAG stops Snakemake while the release job runs (SIGINT: Snakemake lets the running job end,
    within T_KILL, and marks its outputs incomplete), the wrapper says 75 and still writes the
    report; the same command then redoes the release (``--rerun-incomplete``) and finishes."""
    run = _copy(smoke_build, tmp_path / "run")
    receipt = run.work / smoke_build.receipt.relative_to(smoke_build.work)
    receipt.unlink()  # the release job must run (the published folder stays: the job is a no-op rebuild)
    path = os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin", "/bin"])
    # T_DAG must fall inside the release job: after Snakemake's start, before the job ends. Both
    # depend on the machine's speed, so a stop that came too early (no job started) or a run that
    # ended first (the job was quicker) tries the next limit; some limit must stop the job
    tried = []
    for t_dag_s in (8, 5, 11, 3, 14, 18):
        out = tmp_path / f"out-t{t_dag_s}"
        stopped = _wrapper(run, out, path, [receipt], T_DAG=str(t_dag_s), T_KILL="120")
        log = stopped.stdout + stopped.stderr
        tried.append((t_dag_s, stopped.returncode, "localrule release:" in log))
        if stopped.returncode == 0:  # the job ended before T_DAG: do it again with another limit
            assert receipt.is_file(), log[-4000:]
            receipt.unlink()
            continue
        assert stopped.returncode == 75, log[-4000:]
        assert f"stopped at T_DAG={t_dag_s}s" in stopped.stderr and (out / "report.md").is_file()
        if "localrule release:" in log:
            break
    else:
        raise AssertionError(f"no T_DAG stopped the running release job: (T_DAG, exit, job started) {tried}")
    assert "Terminating processes on user request" in log, log[-4000:]
    done = _wrapper(run, tmp_path / "out-2", path, [receipt])
    log = done.stdout + done.stderr
    assert done.returncode == 0, log[-4000:]
    assert "localrule release:" in log, log[-4000:]  # redone, not taken as finished
    assert json.loads(receipt.read_text())["content_sha256"] == json.loads(smoke_build.receipt.read_text())[
        "content_sha256"]
    report = json.loads((tmp_path / "out-2" / "report.json").read_text())
    assert {r["rule"]: r["jobs"] for r in report["rules"]}["release"] == 1
