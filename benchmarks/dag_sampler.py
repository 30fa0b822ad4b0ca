"""Sampler of a Snakemake run's GPU and host memory, for ``benchmarks/dag_run_report.py``.

    python benchmarks/dag_sampler.py --out DIR [--interval-ms 500] [--nvidia-smi nvidia-smi]

Runs until SIGTERM or SIGINT (``benchmarks/gpu_dag_run.sh`` starts it before Snakemake and stops it
after), appending to files in ``DIR`` (made), so several runs on one work folder (a run stopped at
its time limit, then resumed) add to the same samples:

- ``gpu.csv``: ``nvidia-smi --query-gpu=timestamp,index,utilization.gpu,memory.used
  --format=csv,noheader,nounits -lms <interval>`` as nvidia-smi writes it (one line per GPU and
  sample; the timestamp is nvidia-smi's, local time, ``2026/12/18 14:40:07.123``), where nvidia-smi
  is on PATH; no file where it is not;
- ``host.csv``: ``time_s,mem_used_mib,mem_total_mib`` (Unix time; used = MemTotal - MemAvailable of
  ``/proc/meminfo``) every interval;
- ``sampler.jsonl``: one line per start: ``{"start_s", "nvidia_smi" (its path, or null: the GPU
  columns of the report are absent, not zero), "interval_ms", "utc_offset_s"}`` (the local time's offset: nvidia-smi's timestamps are local time).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import time
from pathlib import Path

GPU_QUERY = "timestamp,index,utilization.gpu,memory.used"


def host_memory_mib(meminfo: Path = Path("/proc/meminfo")) -> tuple[float, float]:
    """(used, total) host memory in MiB: MemTotal - MemAvailable, MemTotal."""
    fields = {}
    for line in meminfo.read_text().splitlines():
        name, _, rest = line.partition(":")
        fields[name] = float(rest.split()[0]) / 1024.0  # kB
    return fields["MemTotal"] - fields["MemAvailable"], fields["MemTotal"]


def sample(out: Path, interval_ms: int, nvidia_smi: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    exe = shutil.which(nvidia_smi)
    with open(out / "sampler.jsonl", "a") as f:
        f.write(json.dumps({"start_s": time.time(), "nvidia_smi": exe, "interval_ms": interval_ms,
                            "utc_offset_s": time.localtime().tm_gmtoff})
                + "\n")
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    gpu = None
    if exe is not None:
        gpu_out = open(out / "gpu.csv", "a")
        gpu = subprocess.Popen([exe, f"--query-gpu={GPU_QUERY}", "--format=csv,noheader,nounits",
                                f"-lms={interval_ms}"], stdout=gpu_out, stderr=subprocess.DEVNULL)
    host = out / "host.csv"
    new = not host.exists()
    with open(host, "a", buffering=1) as f:
        if new:
            f.write("time_s,mem_used_mib,mem_total_mib\n")
        while not stop:
            used, total = host_memory_mib()
            f.write(f"{time.time():.3f},{used:.1f},{total:.1f}\n")
            time.sleep(interval_ms / 1000.0)
    if gpu is not None:
        gpu.terminate()
        try:
            gpu.wait(timeout=10)
        except subprocess.TimeoutExpired:
            gpu.kill()
        gpu_out.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="the samples folder (appended to)")
    ap.add_argument("--interval-ms", type=int, default=500)
    ap.add_argument("--nvidia-smi", default="nvidia-smi", help="the nvidia-smi to run (a name on PATH or a path)")
    args = ap.parse_args()
    sample(args.out, args.interval_ms, args.nvidia_smi)


if __name__ == "__main__":
    main()
