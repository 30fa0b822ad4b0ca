"""The per-stage run report's readers and sampler (benchmarks/dag_run_report.py, benchmarks/dag_sampler.py)
on files as the run leaves them: the sampler as a real process stopped by SIGTERM (a stand-in nvidia-smi
on PATH), nvidia-smi's lines with cut and [N/A] ones, benchmark files good and bad. The whole report on a
real Snakemake run is tests/dag/test_run_report.py."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[3] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


report = _load("dag_run_report")

STAND_IN = textwrap.dedent(f"""\
    #!{sys.executable}
    import sys, time
    while True:
        now = time.time()
        print(time.strftime("%Y/%m/%d %H:%M:%S", time.localtime(now)) + f".{{int(now % 1 * 1000):03d}}, 0, 55, 900",
              flush=True)
        time.sleep(0.05)
""")


def test_the_sampler_writes_gpu_and_host_samples_until_sigterm(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "nvidia-smi").write_text(STAND_IN)
    (bin_dir / "nvidia-smi").chmod(0o755)
    out = tmp_path / "samples"
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.Popen([sys.executable, str(BENCH / "dag_sampler.py"), "--out", str(out), "--interval-ms", "50"],
                            env=env)
    time.sleep(2.0)
    t_stop = time.time()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 0
    start = json.loads((out / "sampler.jsonl").read_text())
    assert start["nvidia_smi"] == str(bin_dir / "nvidia-smi") and start["interval_ms"] == 50
    samples = report.read_samples(out)
    assert samples.gpu and all(s[1:] == (55.0, 900.0) for s in samples.gpu)
    assert samples.host and all(0 < used for _, used in samples.host)
    assert all(abs(t - t_stop) < 5 for t, *_ in samples.gpu + samples.host)  # nvidia-smi's local time read back


def test_gpu_lines_cut_or_unreported_are_skipped_and_the_offset_applied(tmp_path):
    (tmp_path / "sampler.jsonl").write_text(json.dumps({"start_s": 0, "nvidia_smi": "/x/nvidia-smi",
                                                        "interval_ms": 500, "utc_offset_s": 3600}) + "\n")
    (tmp_path / "gpu.csv").write_text("2026/12/18 15:00:00.250, 0, 40, 1000\n"
                                      "2026/12/18 15:00:00.750, 0, [N/A], 1000\n"
                                      "2026/12/18 15:00:01.250, 0, 60, 3000\n"
                                      "2026/12/18 15:00:01.7")  # cut by the sampler's stop
    (tmp_path / "host.csv").write_text("time_s,mem_used_mib,mem_total_mib\n1.0,10.0,100.0\n2.0,1")
    samples = report.read_samples(tmp_path)
    utc = 1797602400.0  # 2026-12-18 14:00:00 UTC = 15:00:00 at UTC+1
    assert samples.gpu == [(utc + 0.25, 40.0, 1000.0), (utc + 1.25, 60.0, 3000.0)]
    assert samples.host == [(1.0, 10.0), (2.0, 1.0)]
    job = report.Job("seed", "seed_grasps", "inspire/shard-0000", 1.0, 100.0, utc, utc + 1.0)
    assert report._inside(samples.gpu, [job, job]) == [samples.gpu[0]]  # each sample once
    # no nvidia-smi in any start: GPU absent; no sampler at all: host absent too
    (tmp_path / "sampler.jsonl").write_text(json.dumps({"start_s": 0, "nvidia_smi": None}) + "\n")
    assert report.read_samples(tmp_path).gpu is None and report.read_samples(tmp_path).host
    assert report.read_samples(tmp_path / "none").host is None


def test_a_bad_benchmark_file_is_named(tmp_path):
    tsv = tmp_path / "benchmarks" / "seed" / "seed_grasps" / "inspire" / "shard-0000.tsv"
    tsv.parent.mkdir(parents=True)
    tsv.write_text("s\th:m:s\tmax_rss\n12.5\t0:00:12\tNA\n")
    (job,) = report.read_jobs(tmp_path)
    assert (job.stage, job.rule, job.key, job.wall_s, job.rss_mb) == ("seed", "seed_grasps", "inspire/shard-0000",
                                                                        12.5, None)
    assert job.end_s - job.start_s == 12.5 and job.end_s == tsv.stat().st_mtime
    tsv.write_text("not a benchmark\n")
    with pytest.raises(report.ReportError, match="shard-0000.tsv: not a Snakemake benchmark file"):
        report.read_jobs(tmp_path)
    tsv.write_text("s\tmax_rss\nNA\t3\n")
    with pytest.raises(report.ReportError, match="shard-0000.tsv: wall seconds 's' is not a number"):
        report.read_jobs(tmp_path)


def test_the_work_folder_of_snakemake_arguments(tmp_path):
    overlay = tmp_path / "o.yaml"
    overlay.write_text(f"workdir: {tmp_path / 'w'}\n")
    assert report.workdir_of(["--cores", "2", "--configfile", str(overlay), "--rerun-incomplete"]) == tmp_path / "w"
    assert report.workdir_of(["--configfile", str(overlay), "--config", "workdir=/x/y", "seed=1"]) == Path("/x/y")
    assert report.workdir_of(["-d", str(tmp_path), "--cores", "1"]) == tmp_path / "data" / "work"
