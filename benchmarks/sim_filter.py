"""Simulator-filter benchmark: rollouts per second of lift and articulation trajectories, one process.

    # after `snakemake --cores 2 simulate` (uses the work folder's trajectories and assets)
    python benchmarks/sim_filter.py --workdir data/work --hands shadow inspire ability

    # A/B of physics backends (dexdata.physics registry names), run back to back in this process,
    # 3 rounds (the order alternates), labels compared row by row against the first backend.
    # --load runs Python files first, e.g. an older copy of the SAPIEN backend that registers
    # itself with @dexdata.physics.register_backend("sapien-old")
    python benchmarks/sim_filter.py --backends sapien sapien-old --load /tmp/old_backend.py --repeat 3

One process runs one SAPIEN CPU scene at a time (PhysX CPU steps on one thread), so rollouts/s
here are per CPU core; N cores run N shards in parallel (Snakemake jobs). A rate is the stage's
own (``simulate_shard`` / ``simulate_articulation_trajectories`` summary: reading the objects,
building the simulator, every rollout with its fresh scene), per hand and task over all shards
and timed rounds (with ``--repeat``, the slowest and fastest round in brackets). One untimed
warm-up pass first cooks the meshes, as the first rollouts of a Snakemake job do once. Lift
rollouts are 64 frames + a 0.5 s hold (308 physics steps at 100 Hz; fewer when a decided lift
stops early, see docs/simulate.md), articulation 64 frames + 0.3 s (284 steps).
"""

from __future__ import annotations

import argparse
import os
import runpy
import sys
import tempfile
from pathlib import Path

import pyarrow.parquet as pq

from dexdata.machine import describe as machine
from dexdata.physics import available_backends


def jobs(work: Path, hands: list[str]):
    """(hand, task, shard name, rollouts, run(out_path, cfg, backend) -> summary) for every non-empty input."""
    from dexdata.sim import stage

    out = []
    for hand in hands:
        hand_dir = work / "assets" / "hands" / hand
        objects = sorted((work / "assets" / "objects").iterdir())
        for shard in sorted((work / "trajectories" / hand).glob("*.parquet")):
            n = pq.read_metadata(shard).num_rows
            if n:
                out.append((hand, "lift", shard.stem, n, lambda o, cfg, b, hd=hand_dir, sh=shard, ob=objects:
                            stage.simulate_shard(hd, sh, ob, cfg["simulate"], o, sim_cfg=cfg["objects"]["sim"],
                                                 backend=b)))
        arti = work / "articulation" / "trajectories" / f"{hand}.parquet"
        if arti.is_file() and pq.read_metadata(arti).num_rows:
            arts = sorted((work / "assets" / "articulated").iterdir())
            out.append((hand, "articulation", "all", pq.read_metadata(arti).num_rows,
                        lambda o, cfg, b, hd=hand_dir, a=arti, ob=arts: stage.simulate_articulation_trajectories(
                            hd, a, ob, cfg["simulate"], o, sim_cfg=cfg["objects"]["sim"], backend=b)))
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--workdir", default="data/work")
    p.add_argument("--hands", nargs="+", default=["shadow", "inspire", "ability"])
    p.add_argument("--config", nargs="*", default=[])
    p.add_argument("--backends", nargs="+", default=["sapien"],
                   help="physics backends to time (registry names); labels are compared against the first")
    p.add_argument("--load", type=Path, nargs="*", default=[],
                   help="Python files to run first (each may register a backend with register_backend)")
    p.add_argument("--repeat", type=int, default=1, help="timed rounds (the median round is reported)")
    p.add_argument("--tasks", nargs="+", default=["lift", "articulation"], choices=["lift", "articulation"],
                   help="the tasks to run (e.g. lift only for a backend without articulated objects)")
    args = p.parse_args()
    from dexdata.config import load_config

    cfg = load_config(*args.config)
    work = Path(args.workdir)
    todo = jobs(work, args.hands)
    if not todo:
        sys.exit(f"no trajectories under {work}: run `snakemake --cores 2 simulate` first")
    for path in args.load:
        runpy.run_path(str(path), run_name=f"dexdata_benchmark_{path.stem}")
    todo = [j for j in todo if j[1] in args.tasks]
    unknown = [b for b in args.backends if b not in available_backends()]
    if unknown:
        sys.exit(f"unknown physics backends {unknown}; known: {', '.join(available_backends())}")
    versions = list(dict.fromkeys(args.backends))  # the first is the reference
    print(f"machine: {machine('cpu')}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rates: dict[tuple, list[float]] = {}  # (version, hand, task) -> rollouts/s of each round
    labels: dict[tuple, list] = {}  # (version, hand, task, shard) -> [(success, failure_reason)]
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.repeat + 1):  # round 0: warm-up, untimed
            order = versions if round_ % 2 else versions[::-1]
            for hand, task, shard, n, run in todo:
                for version in order:
                    out = Path(tmp) / f"{version}.parquet"
                    s = run(out, cfg, version)
                    if round_ == 0:
                        labels[(version, hand, task, shard)] = list(zip(
                            *(pq.read_table(out, columns=["success", "failure_reason"]).to_pydict().values())))
                        continue
                    key = (version, hand, task, round_)
                    done, secs = rates.get(key, (0, 0.0))
                    rates[key] = (done + s["rollouts"], secs + s["wall_seconds"])
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")

    def rate(version, hands, task):
        """(rollouts/s over every timed round, slowest round, fastest round), or None."""
        sel = [rates[k] for k in rates if k[0] == version and k[1] in hands and k[2] == task]
        if not sel:
            return None
        per_round = [sum(rates[(version, h, task, r)][0] for h in hands if (version, h, task, r) in rates)
                     / sum(rates[(version, h, task, r)][1] for h in hands if (version, h, task, r) in rates)
                     for r in range(1, args.repeat + 1)]
        return sum(x[0] for x in sel) / sum(x[1] for x in sel), min(per_round), max(per_round)

    def fmt(r):
        return f"{r[0]:.1f}" if args.repeat == 1 else f"{r[0]:.1f} ({r[1]:.1f}-{r[2]:.1f})"

    reference = versions[0]

    def differing(version, hand, task):
        keys = [k for k in labels if k[0] == version and k[1] in hand and k[2] == task]
        return sum(a != b for k in keys for a, b in zip(labels[k], labels[(reference, *k[1:])]))

    head = f"| hand | task | rollouts | {reference} rollouts/s per core |"
    rule = "|---|---|---:|---:|"
    for version in versions[1:]:
        head += f" {version} rollouts/s | {version} vs {reference} | labels differing |"
        rule += "---:|---:|---:|"
    print(f"\n{head}\n{rule}")
    for task in ("lift", "articulation"):
        for hands in [[h] for h in args.hands] + ([args.hands] if len(args.hands) > 1 else []):
            count = sum(n for h, t, _, n, _ in todo if h in hands and t == task)
            ref = rate(reference, hands, task)
            if ref is None:
                continue
            row = f"| {hands[0] if len(hands) == 1 else 'all'} | {task} | {count} | {fmt(ref)} |"
            for version in versions[1:]:
                other = rate(version, hands, task)
                row += f" {fmt(other)} | {other[0] / ref[0]:.2f} | {differing(version, hands, task)} of {count} |"
            print(row)
    print(f"\n{args.repeat} timed round(s): rollouts / seconds over all of them (slowest-fastest round); rates "
          f"include reading the objects and building the simulator")
    for version in versions[1:]:
        print(f"\nsuccess agreement, {version} vs {reference} (confusion: {reference} yes/no x {version} yes/no)")
        print(f"| hand | task | rollouts | agreement | Cohen's kappa | yes/yes | yes/no | no/yes | no/no | "
              f"{reference} success | {version} success |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for task in args.tasks:
            for hands in [[h] for h in args.hands] + ([args.hands] if len(args.hands) > 1 else []):
                pairs = [(a[0], b[0]) for k in labels if k[0] == version and k[1] in hands and k[2] == task
                         for a, b in zip(labels[(reference, *k[1:])], labels[k])]
                if pairs:
                    print(f"| {hands[0] if len(hands) == 1 else 'all'} | {task} | {agreement_row(pairs)} |")


def agreement_row(pairs: list[tuple[bool, bool]]) -> str:
    """Counts, agreement and Cohen's kappa of (reference, other) success pairs."""
    n = len(pairs)
    yy = sum(a and b for a, b in pairs)
    yn = sum(a and not b for a, b in pairs)
    ny = sum(b and not a for a, b in pairs)
    nn = n - yy - yn - ny
    agree = (yy + nn) / n
    p_ref, p_other = (yy + yn) / n, (yy + ny) / n
    chance = p_ref * p_other + (1 - p_ref) * (1 - p_other)
    kappa = (agree - chance) / (1 - chance) if chance < 1 else float("nan")
    return (f"{n} | {100 * agree:.1f}% | {kappa:.2f} | {yy} | {yn} | {ny} | {nn} | {100 * p_ref:.1f}% | "
            f"{100 * p_other:.1f}%")


if __name__ == "__main__":
    main()
