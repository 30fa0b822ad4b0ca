"""The ``dexdata`` console command: what is not a DAG job.

- ``dexdata --version``
- ``dexdata hands [--config FILE]``: the configured hands, their DoF and sphere counts
- ``dexdata config check [FILE]``: validate a config file without running anything
- ``dexdata metrics GRASPS.parquet [--no-sim] [--limit N]``: the DexGraspNet benchmark metrics, per hand
- ``dexdata evaluate [--hands H ...] [--steps N] [--out-root DIR]``: grasp synthesis on the test split
  (DexSimple trained on the train split's seed grasps; docs/results.md)
- ``dexdata verify RELEASE``: every checksum and the schema of a release folder (docs/release.md)
- ``dexdata info RELEASE [--no-verify]``: a release's counts per task/hand, split and round (the
  metadata checked against the checksums, the counts against the data files' row counts first)
- ``dexdata export lerobot RELEASE --out DIR [--hand H] [--overwrite]``: the release as LeRobot
  datasets (v3.0 layout), one per hand (docs/export.md)
- ``dexdata view RELEASE [--port P]`` / ``dexdata view --static RELEASE --out DIR --sample N``: the
  browser viewer of a release (docs/viewer.md)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dexdata import __version__


def _cmd_hands(args: argparse.Namespace) -> int:
    import pyarrow.parquet as pq

    from dexdata import paths
    from dexdata.config import load_config, resolve_path

    cfg = load_config(*args.config)
    workdir = resolve_path(args.workdir or cfg["workdir"], Path.cwd())
    registry = cfg["hands"]["registry"]
    built = set(cfg["hands"]["build"])
    index_path = paths.work_path(workdir, paths.HANDS_INDEX)
    rows = {}
    if index_path.is_file():
        for r in pq.read_table(index_path).to_pylist():
            rows[r["hand"]] = r
    rejects_path = paths.work_path(workdir, paths.HAND_REJECTS)
    rejected = {r["hand"]: r["reason"] for r in pq.read_table(rejects_path).to_pylist()} if rejects_path.is_file() else {}
    header = f"{'hand':<10} {'format':<6} {'dof':>4} {'joints':>6} {'links':>5} {'spheres':>7} {'contacts':>8}  {'build':<5} licence"
    print(header)
    print("-" * len(header))
    for name in sorted(registry):
        entry = registry[name]
        r = rows.get(name)
        dof = len(entry["actuated"])
        spheres = str(r["num_spheres"]) if r else "-"
        contacts = str(r["num_contacts"]) if r else "-"
        joints = str(r["num_joints"]) if r else "-"
        links = str(r["num_links"]) if r else "-"
        print(f"{name:<10} {entry['format']:<6} {dof:>4} {joints:>6} {links:>5} {spheres:>7} {contacts:>8}  "
              f"{('skip' if name in rejected else 'yes') if name in built else 'no':<5} {entry['license']}")
    for name, reason in sorted(rejected.items()):
        print(f"{name}: skipped (hands.on_invalid: skip, {rejects_path}): {reason}")
    if not rows:
        print(f"(sphere and contact counts appear once the assets are built: {index_path} not found;"
              " run `snakemake --cores 2 assets`)")
    return 0


def _cmd_config_check(args: argparse.Namespace) -> int:
    from dexdata.config import REPO_ROOT, load_config
    from dexdata.hands.validate import check_hands

    cfg = load_config(*args.files)  # with hands.on_invalid: stop, an invalid hand raises here
    checks = check_hands(cfg["hands"], REPO_ROOT)
    skipped = [name for name, c in checks.items() if c.errors]
    for name, c in checks.items():
        for w in c.warnings:
            print(f"warning: hand {name!r}: {w}", file=sys.stderr)
        for e in c.errors:
            print(f"skipped (hands.on_invalid: skip): hand {name!r}: {e}", file=sys.stderr)
    if skipped and len(skipped) == len(cfg["hands"]["build"]):
        print("error: hands.on_invalid: skip, but no hand of hands.build can be built", file=sys.stderr)
        return 1
    built = len(cfg["hands"]["build"]) - len(skipped)
    print(f"{' + '.join(map(str, args.files)) or 'default config'}: valid ({len(cfg['objects']['sources'])} object source(s), "
          f"{built} hand(s) to build" + (f", {len(skipped)} skipped: {', '.join(skipped)}" if skipped else "") + ")")
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from dexdata.metrics.__main__ import run

    return run(args)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from dexdata.evaluate.__main__ import run

    return run(args)


def _cmd_verify(args: argparse.Namespace) -> int:
    from dexdata.release import verify_release

    problems = verify_release(args.release)
    for p in problems:
        print(p)
    print(f"{args.release}: {'verified' if not problems else f'{len(problems)} problem(s)'}")
    return 0 if not problems else 1


def _cmd_info(args: argparse.Namespace) -> int:
    from dexdata.release import release_info
    from dexdata.release.verify import count_problems, format_of, metadata_problems

    format_of(args.release)
    problems = [] if args.no_verify else metadata_problems(args.release) + count_problems(args.release)
    for p in problems:
        print(f"warning: {p}", file=sys.stderr)
    if problems:
        print(f"warning: {args.release}: the release does not verify; the counts below are as meta/info.json "
              "states them (`dexdata verify` lists every problem)", file=sys.stderr)
    info = release_info(args.release)
    counts = info["counts"]
    print(f"{info['name']} {info['version']} (format {info['format_version']}, {info['fps']} Hz): "
          f"{counts['total']} demonstrations")
    for key in ("by_task_hand", "by_split", "by_round"):
        print(f"  {key.removeprefix('by_').replace('_', '/')}:")
        for k, v in sorted(counts[key].items()):
            print(f"    {k:<32} {v:>8}")
    return 1 if problems else 0


def _cmd_export_lerobot(args: argparse.Namespace) -> int:
    from dexdata.export import export_lerobot

    summary = export_lerobot(args.release, args.out, hand=args.hand, overwrite=args.overwrite)
    for hand, s in summary["datasets"].items():
        print(f"{s['path']}: LeRobot {summary['codebase_version']} dataset of {hand}, {s['episodes']} episodes, "
              f"{s['frames']} frames, {s['tasks']} tasks, {s['fps']} fps")
    for hand in summary["skipped"]:
        print(f"{hand}: no demonstrations, not exported")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from dexdata.view.app import run

    if args.static and args.out is None:
        raise SystemExit("dexdata view --static: --out DIR is required")
    return run(args.release, port=args.port, host=args.host, static_out=args.out if args.static else None,
               sample=args.sample, seed=args.seed, work=args.work, overwrite=args.overwrite)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dexdata", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"dexdata {__version__}")
    sub = p.add_subparsers(dest="command")

    h = sub.add_parser("hands", help="list the configured hands with their DoF and sphere counts")
    h.add_argument("--config", type=Path, nargs="*", default=[],
                   help="overlay config files, merged over config/config.yaml (as --configfile)")
    h.add_argument("--workdir", type=Path, default=None, help="override the config's workdir")
    h.set_defaults(func=_cmd_hands)

    c = sub.add_parser("config", help="configuration tools")
    csub = c.add_subparsers(dest="config_command", required=True)
    cc = csub.add_parser("check", help="validate a config file")
    cc.add_argument("files", type=Path, nargs="*", help="overlay files (default: the embedded config)")
    cc.set_defaults(func=_cmd_config_check)

    from dexdata.metrics.__main__ import add_arguments as _metrics_arguments

    m = sub.add_parser("metrics", help="success rate, Q1, penetration and joint entropy of a grasp table")
    _metrics_arguments(m)
    m.set_defaults(func=_cmd_metrics)

    from dexdata.evaluate.__main__ import add_arguments as _evaluate_arguments

    e = sub.add_parser("evaluate", help="DexSimple grasp synthesis on the test split, with ablations (docs/results.md)")
    _evaluate_arguments(e)
    e.set_defaults(func=_cmd_evaluate)

    v = sub.add_parser("verify", help="check every checksum and the schema of a release")
    v.add_argument("release", type=Path, help="<root>/<name>/<version> folder")
    v.set_defaults(func=_cmd_verify)
    i = sub.add_parser("info", help="counts of a release per task/hand, split and round")
    i.add_argument("release", type=Path)
    i.add_argument("--no-verify", action="store_true",
                   help="print meta/info.json as it is, without checking it against the checksums and data files")
    i.set_defaults(func=_cmd_info)

    x = sub.add_parser("export", help="export a release into another dataset layout")
    xsub = x.add_subparsers(dest="export_command", required=True)
    xl = xsub.add_parser("lerobot", help="LeRobot datasets (v3.0 layout), one per hand (docs/export.md)")
    xl.add_argument("release", type=Path, help="<root>/<name>/<version> folder")
    xl.add_argument("--out", type=Path, required=True,
                    help="output folder: one sub-folder per hand, or the dataset itself with --hand")
    xl.add_argument("--hand", default=None, help="export only this hand, into --out itself")
    xl.add_argument("--overwrite", action="store_true", help="replace an existing non-empty --out (a previous export)")
    xl.set_defaults(func=_cmd_export_lerobot)

    w = sub.add_parser("view", help="browse and play a release's demonstrations in 3D (docs/viewer.md)")
    w.add_argument("release", type=Path, help="<root>/<name>/<version> folder")
    w.add_argument("--port", type=int, default=8765, help="port of the local server (0: any free port)")
    w.add_argument("--host", default="127.0.0.1", help="address to bind")
    w.add_argument("--static", action="store_true", help="write the viewer as static files instead of serving")
    w.add_argument("--out", type=Path, default=None, help="--static: output folder")
    w.add_argument("--sample", type=int, default=20, help="--static: number of sampled demonstrations")
    w.add_argument("--seed", type=int, default=0, help="--static: seed of the sample")
    w.add_argument("--work", type=Path, default=None,
                   help="the work folder with the meshes (default: the one the release's manifest names)")
    w.add_argument("--overwrite", action="store_true", help="--static: replace a non-empty --out")
    w.set_defaults(func=_cmd_view)
    return p


def main(argv: list[str] | None = None) -> int:
    from dexdata.errors import DexdataError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except DexdataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
