"""Entry point of the release rule: ``python -m dexdata.release build ...``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.release")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("build", help="publish <root>/<name>/<version>/ from the engine's outputs")
    s.add_argument("--lift-datasets", type=Path, nargs="*", default=[], help="generate/<hand>/round-R/dataset.parquet")
    s.add_argument("--articulation", type=Path, nargs="*", default=[],
                   help="per hand, three paths: articulation seed, trajectories, simulate tables")
    s.add_argument("--objects-index", type=Path, required=True)
    s.add_argument("--generate-summary", type=Path, default=None)
    s.add_argument("--workdir", type=Path, required=True)
    s.add_argument("--config", type=json_arg, required=True, help="the resolved config (JSON)")
    s.add_argument("--licences", type=json_arg, required=True, help="hand -> licence (JSON)")
    s.add_argument("--out", type=Path, required=True, help="receipt JSON")
    s.add_argument("--out-report", type=Path, default=None, help="copy of the published report.html")
    s.add_argument("--root", type=Path, default=None,
                   help="where releases go (default: release.root of --config, relative to the repository root)")
    s.add_argument("--repo", type=Path, default=None, help="the workflow's checkout (git commit in the manifest)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.config import resolve_path
    from dexdata.release.build import build_release

    if len(args.articulation) % 3:
        raise ValueError("--articulation takes three paths per hand (seed, trajectories, simulate)")
    arti = [tuple(args.articulation[i:i + 3]) for i in range(0, len(args.articulation), 3)]
    rel = args.config["release"]
    root = args.root if args.root is not None else resolve_path(rel["root"])
    result = build_release(rel["name"], rel["version"], root, args.lift_datasets, arti,
                           args.objects_index, float(args.config["objects"]["test_fraction"]), args.workdir,
                           args.generate_summary, args.config, args.licences, args.out,
                           int(rel["rows_per_group"]), int(rel["rows_per_file"]),
                           date_published=rel.get("date_published"), url=rel.get("url"),
                           out_report=args.out_report, repo=args.repo)
    log.info("release: %s", json.dumps(result, sort_keys=True, default=str)[:2000])
    return 0


if __name__ == "__main__":
    run_main(main)
