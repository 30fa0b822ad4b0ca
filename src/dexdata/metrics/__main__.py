"""``python -m dexdata.metrics <grasps.parquet> [--workdir DIR] [--config FILE ...] [--no-sim] [--limit N]``.

Prints the per-hand summary table (same as ``dexdata metrics``); ``--out`` writes the grasp
table with the metric columns, ``--json`` the summary.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("grasps", type=Path, help="grasp table (Parquet)")
    p.add_argument("--workdir", type=Path, default=None, help="override the config's workdir")
    p.add_argument("--config", type=Path, nargs="*", default=[], help="overlay config files")
    p.add_argument("--no-sim", action="store_true", help="skip the SAPIEN success test")
    p.add_argument("--limit", type=int, default=None, help="only the first N grasps")
    p.add_argument("--out", type=Path, default=None, help="write the grasps with metric columns here")
    p.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")


def run(args: argparse.Namespace) -> int:
    import pyarrow.parquet as pq

    from dexdata.config import load_config, resolve_path
    from dexdata.io import write_parquet
    from dexdata.metrics.evaluate import evaluate_grasps, format_summary, summary_json, with_metrics

    if not args.grasps.is_file():
        print(f"error: {args.grasps}: grasp table not found", file=sys.stderr)
        return 1
    cfg = load_config(*args.config)
    workdir = resolve_path(args.workdir or cfg["workdir"], Path.cwd())
    table = pq.read_table(args.grasps)
    try:
        per_grasp, summary = evaluate_grasps(table, workdir, cfg, simulate=not args.no_sim, limit=args.limit)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(format_summary(summary))
    if args.out is not None:
        write_parquet(args.out, with_metrics(table, per_grasp))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(summary_json(summary) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m dexdata.metrics", description=__doc__.splitlines()[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
