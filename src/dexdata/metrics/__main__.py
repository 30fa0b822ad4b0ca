"""``python -m dexdata.metrics <grasps.parquet|folder> ... [--workdir DIR] [--config FILE ...] [--no-sim]``.

Several tables (or folders of them, e.g. ``data/work/seed/shadow``) are evaluated together.

Prints the per-hand summary table (same as ``dexdata metrics``); ``--out`` writes the grasp
table with the metric columns, ``--json`` the summary.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("grasps", type=Path, nargs="+", help="grasp tables (Parquet files or folders of them)")
    p.add_argument("--workdir", type=Path, default=None, help="override the config's workdir")
    p.add_argument("--config", type=Path, nargs="*", default=[], help="overlay config files")
    p.add_argument("--no-sim", action="store_true", help="skip the SAPIEN success test")
    p.add_argument("--limit", type=int, default=None, help="only the first N grasps")
    p.add_argument("--out", type=Path, default=None, help="write the grasps with metric columns here")
    p.add_argument("--json", type=Path, default=None, help="write the summary as JSON here")


def run(args: argparse.Namespace) -> int:
    from dexdata.config import load_config, resolve_path
    from dexdata.io import write_parquet
    from dexdata.metrics.grasps import evaluate_grasps, format_summary, summary_json, with_metrics

    files: list[Path] = []
    for p in args.grasps:
        if p.is_dir():
            files += sorted(p.glob("*.parquet"))
        elif p.is_file():
            files.append(p)
        else:
            print(f"error: {p}: grasp table not found", file=sys.stderr)
            return 1
    if not files:
        print(f"error: no grasp tables in {', '.join(map(str, args.grasps))}", file=sys.stderr)
        return 1
    cfg = load_config(*args.config)
    workdir = resolve_path(args.workdir or cfg["workdir"], Path.cwd())
    try:
        table = read_grasp_tables(files)
        per_grasp, summary = evaluate_grasps(
            table, workdir, {"metrics": cfg["grasp"]["metrics"], "objects": cfg["objects"]},
            simulate=not args.no_sim, limit=args.limit)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(format_summary(summary))
    if args.out is not None:
        write_parquet(args.out, with_metrics(table, per_grasp))
    if args.json is not None:
        from dexdata.io import atomic_path

        with atomic_path(args.json) as tmp:
            tmp.write_text(summary_json(summary) + "\n")
    return 0


def read_grasp_tables(files: list[Path]):
    """One grasp table from several (the grasp columns; joint names of every hand merged)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from dexdata.grasp.schema import GRASP_FIELDS, grasp_schema, joint_names_of

    names: dict[str, list[str]] = {}
    parts = []
    for f in files:
        t = pq.read_table(f)
        for hand, joints in joint_names_of(t.schema).items():
            if names.setdefault(hand, joints) != joints:
                raise ValueError(f"{f}: hand {hand!r} has other joint names than in the other tables")
        missing = [c.name for c in GRASP_FIELDS if c.name not in t.schema.names]
        if missing:
            raise ValueError(f"{f}: not a grasp table, missing columns {missing}")
        parts.append(t.select([c.name for c in GRASP_FIELDS]).cast(grasp_schema({}).remove_metadata()))
    return pa.concat_tables(parts).replace_schema_metadata(grasp_schema(names).metadata)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m dexdata.metrics", description=__doc__.splitlines()[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
