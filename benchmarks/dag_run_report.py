"""Per-stage report of a Snakemake run of the DAG: jobs, wall time, GPU busy share, peak GPU and host
memory, demonstrations produced (issue #15 item 3).

    python benchmarks/dag_run_report.py --work WORK [--samples DIR] [--out report.md] [--json report.json]
    python benchmarks/dag_run_report.py workdir -- <snakemake args>   # the work folder the args build

Joins three things the run leaves in the work folder:

- each job's Snakemake benchmark file, ``benchmarks/<stage>/<rule>/<key>.tsv`` (``s``: wall
  seconds, ``max_rss``: peak RSS in MB): the job's time window is ``[mtime - s, mtime]`` (Snakemake
  writes the file when the job's process has ended; checked against Snakemake's own log in
  ``tests/dag/test_run_report.py``). A work folder copied without its mtimes (``cp`` without ``-p``)
  loses the windows: the GPU and host columns then match no sample;
- the samples of ``benchmarks/dag_sampler.py`` (``--samples``: ``gpu.csv`` from nvidia-smi,
  ``host.csv``, ``sampler.jsonl``): a rule's GPU busy share is the mean ``utilization.gpu`` of the
  samples inside any of its jobs' windows, its peak GPU memory the largest ``memory.used``, its
  peak host memory the largest used host memory (MemTotal - MemAvailable: every process, so
  concurrent jobs share it). Jobs that ran at once share the samples of their overlap, and on a
  machine of several cards the share is over every card's samples (nvidia-smi's ``index``);
- the rule's outputs, where a row count means demonstrations: seed grasps, planned trajectories,
  simulator successes, proposals, round datasets (the last round of each hand), the release's rows
  (``DEMOS``); and each job log's ``[dexdata-compute]`` line (``dexdata.devices``): the device.

Per rule: ``jobs`` (benchmark files), ``wall_s`` (their sum), ``span_s`` (first start to last end:
the rule's critical span in the run), ``gpu_busy_pct``, ``gpu_mem_peak_mib``, ``host_mem_peak_mib``,
``rss_peak_mb`` (the largest job's peak RSS), ``demos``. GPU columns are ``absent`` (not zero) where
no nvidia-smi sampled the run, ``-`` where it did but no sample fell in the rule's windows (jobs
that ran before the sampler, e.g. in an earlier run without it). The first line is the machine
(``dexdata.machine.describe``).
"""

from __future__ import annotations

import argparse
import bisect
import calendar
import csv
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq

from dexdata import paths
from dexdata.config import load_config
from dexdata.devices import read_compute
from dexdata.machine import describe as machine

ABSENT = "absent"  # no nvidia-smi sampled the run
NO_SAMPLE = "-"  # sampled, but not while this rule ran
STAGE_ORDER = ("assets", "seed", "trajectories", "simulate", "articulation", "generate", "release", "evaluate",
               "benchmark")

# rule -> (output template, what counts, label): "rows" of every file, "success" (the simulator's
# accepted rows), "last" (the rows of each hand's last round), "release" (the published rows)
DEMOS = {
    "seed_grasps": (paths.SEED_SHARD, "rows", "seed grasps"),
    "plan_trajectories": (paths.TRAJ_SHARD, "rows", "trajectories"),
    "simulate_lift": (paths.SIM_SHARD, "success", "successes"),
    "seed_articulation": (paths.ARTI_SEED, "rows", "key poses"),
    "plan_articulation": (paths.ARTI_TRAJ, "rows", "trajectories"),
    "simulate_articulation": (paths.ARTI_SIM, "success", "successes"),
    "seed_dataset": (paths.GEN_SEED_DATASET, "rows", "round-0 rows"),
    "propose": (paths.GEN_PROPOSALS, "rows", "proposals"),
    "plan_generated": (paths.GEN_TRAJ, "rows", "trajectories"),
    "simulate_generated": (paths.GEN_SIM, "success", "successes"),
    "merge_round": (paths.GEN_DATASET, "last", "last-round rows"),
    "propose_articulation": (paths.GEN_ARTI_PROPOSALS, "rows", "proposals"),
    "plan_articulation_generated": (paths.GEN_ARTI_PROP_TRAJ, "rows", "trajectories"),
    "simulate_articulation_generated": (paths.GEN_ARTI_PROP_SIM, "success", "successes"),
    "merge_articulation_round": (paths.GEN_ARTI_KEYS, "last", "last-round rows"),
    "release": (paths.RELEASE_RECEIPT, "release", "release rows"),
}


class ReportError(Exception):
    """A file of the run that cannot be read: the message names it and why."""


@dataclass
class Job:
    stage: str
    rule: str
    key: str
    wall_s: float
    rss_mb: float | None
    start_s: float
    end_s: float


@dataclass
class Samples:
    gpu: list[tuple[float, float, float]] | None  # (time_s, utilization %, memory.used MiB); None: no nvidia-smi
    host: list[tuple[float, float]] | None = None  # (time_s, used MiB); None: no sampler ran


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None  # Snakemake writes NA / - where it could not measure


def read_jobs(work: Path) -> list[Job]:
    """Every job's benchmark file under ``work/benchmarks/<stage>/<rule>/``; its window ends at the
    file's mtime (one row per job: a ``repeat()`` benchmark's rows are summed)."""
    root = work / "benchmarks"
    jobs = []
    for tsv in sorted(root.glob("*/*/**/*.tsv")):
        stage, rule = tsv.relative_to(root).parts[:2]
        with open(tsv, newline="") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
        if not rows or "s" not in rows[0]:
            raise ReportError(f"{tsv}: not a Snakemake benchmark file (no header with 's', or no row)")
        walls = [_number(r["s"]) for r in rows]
        if None in walls:
            raise ReportError(f"{tsv}: wall seconds 's' is not a number: {[r['s'] for r in rows]}")
        rss = [v for v in (_number(r.get("max_rss", "NA")) for r in rows) if v is not None]
        end = tsv.stat().st_mtime
        wall = float(sum(walls))
        key = tsv.relative_to(root / stage / rule).with_suffix("").as_posix()
        jobs.append(Job(stage, rule, key, wall, max(rss) if rss else None, end - wall, end))
    return jobs


def read_samples(folder: Path | None) -> Samples:
    """The sampler's files (module doc); no folder or no nvidia-smi in any of its starts: GPU absent."""
    if folder is None or not (folder / "sampler.jsonl").is_file():
        return Samples(gpu=None, host=None)
    starts = [json.loads(line) for line in (folder / "sampler.jsonl").read_text().splitlines() if line.strip()]
    host = []
    if (folder / "host.csv").is_file():
        with open(folder / "host.csv", newline="") as f:
            for r in csv.DictReader(f):
                t, used = _number(r.get("time_s", "")), _number(r.get("mem_used_mib", ""))
                if t is not None and used is not None:  # a line cut by the sampler's stop is skipped
                    host.append((t, used))
    if not any(s.get("nvidia_smi") for s in starts):
        return Samples(gpu=None, host=sorted(host))
    offset = int(starts[-1].get("utc_offset_s", 0))
    gpu = []
    path = folder / "gpu.csv"
    for number, line in enumerate(path.read_text().splitlines() if path.is_file() else [], 1):
        parts = [p.strip() for p in line.split(",")]
        if len(parts) not in (3, 4):  # timestamp[, index], utilization.gpu, memory.used
            continue  # a line cut by the sampler's stop, or nvidia-smi's message
        try:
            stamp = time.strptime(parts[0].split(".")[0], "%Y/%m/%d %H:%M:%S")
        except ValueError:
            continue
        frac = float("0." + parts[0].split(".")[1]) if "." in parts[0] else 0.0
        util, mem = _number(parts[-2]), _number(parts[-1])
        if util is None or mem is None:  # [N/A] on a card that does not report it
            continue
        gpu.append((calendar.timegm(stamp) - offset + frac, util, mem))
    return Samples(gpu=sorted(gpu), host=sorted(host))


def _inside(samples: list[tuple], jobs: list[Job]) -> list[tuple]:
    """The samples (sorted by time, first field) inside any of the jobs' windows, each once."""
    times = [s[0] for s in samples]
    picked: set[int] = set()
    for j in jobs:
        picked.update(range(bisect.bisect_left(times, j.start_s), bisect.bisect_right(times, j.end_s)))
    return [samples[i] for i in sorted(picked)]


def demos_of(work: Path, rule: str) -> tuple[int, str] | None:
    """(count, what) of the rule's outputs (``DEMOS``); None for a rule whose rows are no demonstrations."""
    if rule not in DEMOS:
        return None
    template, how, label = DEMOS[rule]
    pattern = template
    for name in ("hand", "shard", "round", "name", "version"):
        pattern = pattern.replace("{" + name + "}", "*")
    files = sorted(work.glob(pattern))
    if how == "release":
        total = 0
        for receipt in files:
            if receipt.name.endswith(("-config.json", "-report.html")):
                continue
            info = Path(json.loads(receipt.read_text())["path"]) / "meta" / "info.json"
            try:
                total += int(json.loads(info.read_text())["counts"]["total"])
            except (OSError, ValueError, KeyError) as exc:
                raise ReportError(f"{info}: the release's counts cannot be read ({exc})") from exc
        return total, label
    if how == "last":
        last: dict[Path, Path] = {}
        for f in files:  # .../<hand>/round-<r>/<file>: keep each hand's highest round
            hand = f.parent.parent
            r = int(f.parent.name.split("-")[1])
            if hand not in last or r > int(last[hand].parent.name.split("-")[1]):
                last[hand] = f
        files = sorted(last.values())
    total = 0
    for f in files:
        try:
            if how == "success":
                total += int(pc.sum(pq.read_table(f, columns=["success"]).column("success")).as_py() or 0)
            else:
                total += pq.ParquetFile(f).metadata.num_rows
        except Exception as exc:  # pyarrow's errors have no common base
            raise ReportError(f"{f}: not a readable output table of {rule} ({exc})") from exc
    return total, label


def devices_of(work: Path, jobs: list[Job]) -> str:
    """The devices the rule's jobs logged (``[dexdata-compute]`` lines): ``cpu``, or the card's name;
    empty for jobs that lease no device."""
    seen = []
    for j in jobs:
        for e in read_compute(work / paths.LOG.format(stage=j.stage, rule=j.rule, key=j.key)):
            name = e.get("name") or e["device"]
            if name not in seen:
                seen.append(name)
    return ", ".join(seen)


def _fmt(v, spec: str) -> str:
    return v if isinstance(v, str) else format(v, spec)


def _measure(work: Path, js: list[Job], samples: Samples, rule: str | None) -> dict:
    """The columns of one group of jobs (a rule's, or a stage's with ``rule`` None)."""
    row = {"jobs": len(js), "wall_s": sum(j.wall_s for j in js),
           "span_s": max(j.end_s for j in js) - min(j.start_s for j in js)}
    if samples.gpu is None:
        row["gpu_busy_pct"] = row["gpu_mem_peak_mib"] = ABSENT
    else:
        inside = _inside(samples.gpu, js)
        row["gpu_busy_pct"] = sum(s[1] for s in inside) / len(inside) if inside else NO_SAMPLE
        row["gpu_mem_peak_mib"] = max(s[2] for s in inside) if inside else NO_SAMPLE
        row["gpu_samples"] = len(inside)
    if samples.host is None:
        row["host_mem_peak_mib"] = ABSENT
    else:
        host = [s[1] for s in _inside(samples.host, js)]
        row["host_mem_peak_mib"] = max(host) if host else NO_SAMPLE
    rss = [j.rss_mb for j in js if j.rss_mb is not None]
    row["rss_peak_mb"] = max(rss) if rss else NO_SAMPLE
    row["device"] = devices_of(work, js)
    demos = demos_of(work, rule) if rule is not None else None
    row["demos"], row["demos_what"] = demos if demos else ("", "")
    return row


def _groups(jobs: list[Job], by_rule: bool) -> list[tuple[tuple[str, str], list[Job]]]:
    groups: dict[tuple[str, str], list[Job]] = {}
    for j in jobs:
        groups.setdefault((j.stage, j.rule if by_rule else ""), []).append(j)
    order = {s: i for i, s in enumerate(STAGE_ORDER)}
    return sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], len(order)), min(j.start_s for j in kv[1])))


def rule_rows(work: Path, jobs: list[Job], samples: Samples) -> list[dict]:
    """One row per rule, in stage order, then by first start."""
    return [{"stage": stage, "rule": rule, **_measure(work, js, samples, rule)}
            for (stage, rule), js in _groups(jobs, by_rule=True)]


def stage_rows(work: Path, jobs: list[Job], samples: Samples) -> list[dict]:
    """One row per stage: its jobs together (the GPU and host columns over all their windows)."""
    return [{"stage": stage, "rule": "(all)", **_measure(work, js, samples, None)}
            for (stage, _), js in _groups(jobs, by_rule=False)]


COLUMNS = [("stage", "s"), ("rule", "s"), ("jobs", "d"), ("wall_s", ".1f"), ("span_s", ".1f"),
           ("gpu_busy_pct", ".1f"), ("gpu_mem_peak_mib", ".0f"), ("host_mem_peak_mib", ".0f"),
           ("rss_peak_mb", ".0f"), ("demos", "s"), ("device", "s")]


def _table(rows: list[dict]) -> list[str]:
    lines = ["| " + " | ".join(c for c, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = []
        for c, spec in COLUMNS:
            v = r.get(c, "")
            if c == "demos" and v != "":
                v = f"{v} {r['demos_what']}"
            cells.append(_fmt(v, spec) if v != "" else "")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown(rules: list[dict], stages: list[dict], machine_line: str, jobs: list[Job], samples: Samples) -> str:
    lines = [f"Machine: {machine_line}"]
    if jobs:
        span = max(j.end_s for j in jobs) - min(j.start_s for j in jobs)
        gpu = f"{ABSENT} (no nvidia-smi)" if samples.gpu is None else str(len(samples.gpu))
        host = ABSENT if samples.host is None else str(len(samples.host))
        lines.append(f"Jobs: {len(jobs)}, first start to last end {span:.1f} s; GPU samples: {gpu}; "
                     f"host samples: {host}")
    lines += ["", "Per rule:", "", *_table(rules), "", "Per stage:", "", *_table(stages)]
    return "\n".join(lines) + "\n"


def report(work: Path, samples_dir: Path | None) -> tuple[str, dict]:
    jobs = read_jobs(work)
    samples = read_samples(samples_dir)
    rules, stages = rule_rows(work, jobs, samples), stage_rows(work, jobs, samples)
    line = machine("cpu" if samples.gpu is None else "cuda")
    return markdown(rules, stages, line, jobs, samples), {
        "machine": line, "jobs": len(jobs), "rules": rules, "stages": stages, "gpu_sampled": samples.gpu is not None}


def workdir_of(snakemake_args: list[str]) -> Path:
    """The work folder the Snakemake arguments build: ``--config workdir=...`` where given, else the
    resolved config's ``workdir`` over their ``--configfile(s)`` (the default config without any);
    relative to ``--directory`` where given."""
    files, directory, given, i = [], Path.cwd(), None, 0
    while i < len(snakemake_args):
        a = snakemake_args[i]
        if a in ("--configfile", "--configfiles"):
            i += 1
            while i < len(snakemake_args) and not snakemake_args[i].startswith("-"):
                files.append(snakemake_args[i])
                i += 1
            continue
        if a in ("--config", "-C"):
            i += 1
            while i < len(snakemake_args) and not snakemake_args[i].startswith("-"):
                if snakemake_args[i].startswith("workdir="):
                    given = snakemake_args[i].split("=", 1)[1]
                i += 1
            continue
        if a in ("--directory", "-d") and i + 1 < len(snakemake_args):
            directory = Path(snakemake_args[i + 1])
        i += 1
    work = Path(given if given is not None else load_config(*files)["workdir"])
    return work if work.is_absolute() else directory / work


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["workdir"]:
        print(workdir_of(argv[2:] if argv[1:2] == ["--"] else argv[1:]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True, help="the run's work folder")
    ap.add_argument("--samples", type=Path, default=None, help="benchmarks/dag_sampler.py's folder")
    ap.add_argument("--out", type=Path, default=None, help="write the table (markdown) here too")
    ap.add_argument("--json", type=Path, default=None, help="write the rows as JSON here")
    args = ap.parse_args(argv)
    if not (args.work / "benchmarks").is_dir():
        print(f"error: {args.work}: no benchmarks/ folder (not a work folder Snakemake ran in)", file=sys.stderr)
        return 1
    try:
        text, data = report(args.work, args.samples)
    except ReportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(text, end="")
    if args.out:
        args.out.write_text(text)
    if args.json:
        args.json.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
