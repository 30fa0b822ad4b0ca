"""Entry point of the release rule: ``python -m dexdata.release build ...``."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging


COMMANDS = {
    "build": Command("publish <root>/<name>/<version>/ from the engine's outputs", {
        "lift_datasets": Opt("paths", "generate/<hand>/round-R/dataset.parquet", default=[], rule=True),
        "articulation": Opt("paths", "per hand, three paths: articulation seed, trajectories, simulate tables",
                            default=[], rule=True),
        "objects_index": Opt("path", rule=True),
        "generate_summary": Opt("path", default=None, rule=True),
        "workdir": Opt("path", "the work folder as the job sees it"),
        "config": Opt("path", "the resolved config, kernel_cache apart, as JSON (recorded in the manifest):"
                              " the file rule release_config writes", rule=True),
        "kernel_cache": Opt("str", "the config's kernel_cache, put back into --config (a cache location: no"
                                   " rule reruns on it)", default=None),
        "licences": Opt("value", "hand -> licence"),
        "out": Opt("path", "receipt JSON", rule=True),
        "out_report": Opt("path", "copy of the published report.html", default=None, rule=True),
        "root": Opt("path", "where releases go (default: release.root of --config, relative to the repository"
                            " root)", default=None),
        "repo": Opt("path", "the workflow's checkout (git commit in the manifest)", default=None),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.release", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.config import read_resolved_config, resolve_path
    from dexdata.release.stage import build_release

    if len(args.articulation) % 3:
        raise ValueError("--articulation takes three paths per hand (seed, trajectories, simulate)")
    arti = [tuple(args.articulation[i:i + 3]) for i in range(0, len(args.articulation), 3)]
    config = read_resolved_config(args.config)
    config = config if args.kernel_cache is None else {**config, "kernel_cache": args.kernel_cache}
    config = {k: config[k] for k in sorted(config)}
    rel = config["release"]
    root = args.root if args.root is not None else resolve_path(rel["root"])
    result = build_release(rel["name"], rel["version"], root, args.lift_datasets, arti,
                           args.objects_index, float(config["objects"]["test_fraction"]), args.workdir,
                           args.generate_summary, config, args.licences, args.out,
                           int(rel["rows_per_group"]), int(rel["rows_per_file"]),
                           date_published=rel.get("date_published"), url=rel.get("url"),
                           out_report=args.out_report, repo=args.repo)
    log.info("release: %s", json.dumps(result, sort_keys=True, default=str)[:2000])
    return 0


if __name__ == "__main__":
    run_main(main)
