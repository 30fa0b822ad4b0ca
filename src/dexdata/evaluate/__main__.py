"""Entry points of the evaluation stage.

- ``python -m dexdata.evaluate synthesis ...``: one hand (the rule ``evaluate_synthesis``);
- ``python -m dexdata.evaluate report ...``: every hand's rows as CSV + Markdown (``evaluate_report``);
- ``dexdata evaluate [--config FILE ...] [--workdir DIR] [--hands H ...] [--out-root DIR]``: both, on a
  work folder whose seed grasps and assets are built (no Snakemake), printing the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device
from dexdata.evaluate import config_slice


COMMANDS = {
    "synthesis": Command("train, sample, refine and measure one hand on the test split", {
        "hand_dir": Opt("path", "assets/hands/<hand>"),
        "seed_grasps": Opt("paths", "seed/<hand>/<shard>.parquet", default=[], rule=True),
        "object_dirs": Opt("paths", default=[]),
        "objects_index": Opt("path", "assets/objects.parquet (the split)", rule=True),
        "workdir": Opt("path", "work folder (hand model, object paths)"),
        "config": Opt("value", "the config slice (see config_slice)"),
        "seed": Opt("int"),
        "device": Opt("str", default="cpu"),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "out": Opt("path", "results table (Parquet)", rule=True),
        "summary": Opt("path", "results JSON", rule=True),
        "grasps": Opt("path", "every measured grasp (Parquet)", rule=True),
        "models_dir": Opt("path", "<variant>.pt and training curves"),
        "learning_curve": Opt("paths", "with evaluate.train_sizes: learning_curve.csv and learning_curve.png",
                              default=[], rule=True),
    }),
    "report": Command("every hand's results as one CSV and a Markdown table", {
        "summaries": Opt("paths+", "evaluate/<hand>/results.json", rule=True),
        "csv": Opt("path", rule=True),
        "md": Opt("path", rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.evaluate", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.evaluate import stage as synthesis
    if args.step == "synthesis":
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        with lease_device(args.device) as device:
            result = synthesis.evaluate_synthesis(args.hand_dir, args.seed_grasps, args.object_dirs,
                                                  args.objects_index, args.workdir, args.config, args.seed, device,
                                                  args.out, args.summary, args.grasps, args.models_dir,
                                                  out_learning_curve=args.learning_curve or None)
    else:
        result = synthesis.write_report(args.summaries, args.csv, args.md)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


# -- `dexdata evaluate` --------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, nargs="*", default=[], help="overlay config files")
    p.add_argument("--workdir", type=Path, default=None, help="override the config's workdir (read)")
    p.add_argument("--out-root", type=Path, default=None,
                   help="write evaluate/... under this folder instead of the work folder")
    p.add_argument("--hands", nargs="+", default=None, help="override evaluate.hands")
    p.add_argument("--steps", type=int, default=None, help="override evaluate.steps")
    p.add_argument("--samples-per-item", type=int, default=None, help="override evaluate.samples_per_item")
    p.add_argument("--device", default=None, help="override the config's device")
    p.add_argument("--kernel-cache", type=Path, default=None, help="override the config's kernel_cache")


def run(args: argparse.Namespace) -> int:
    from dexdata import paths
    from dexdata.config import load_config, resolve_path
    from dexdata.evaluate import stage as synthesis
    from dexdata.kernels_setup import init_warp

    setup_logging()
    cfg = load_config(*args.config)
    workdir = resolve_path(args.workdir or cfg["workdir"], Path.cwd())
    out_root = args.out_root or workdir
    for key in ("steps", "samples_per_item"):
        if getattr(args, key) is not None:
            cfg["evaluate"][key] = getattr(args, key)
    hands = args.hands or cfg["evaluate"]["hands"]
    with lease_device(args.device or cfg["device"]) as device:
        init_warp(args.kernel_cache or resolve_path(cfg["kernel_cache"], Path.cwd()))
        object_dirs = sorted(p for p in (workdir / "assets" / "objects").glob("*") if p.is_dir())
        summaries = []
        for hand in hands:
            seeds = sorted(paths.work_path(workdir, paths.SEED_SHARD, hand=hand, shard="x").parent.glob("shard-*.parquet"))
            if not seeds:
                print(f"error: no seed grasp tables of {hand!r} under {workdir / 'seed' / hand} "
                      "(run `snakemake --cores 2 seed` first)", file=sys.stderr)
                return 1
            summary = paths.work_path(out_root, paths.EVAL_RESULTS_JSON, hand=hand)
            synthesis.evaluate_synthesis(
                paths.work_path(workdir, paths.HAND_DIR, hand=hand), seeds, object_dirs,
                paths.work_path(workdir, paths.OBJECTS_INDEX), workdir, config_slice(cfg), cfg["seed"], device,
                paths.work_path(out_root, paths.EVAL_RESULTS, hand=hand), summary,
                paths.work_path(out_root, paths.EVAL_GRASPS, hand=hand),
                paths.work_path(out_root, paths.EVAL_MODELS_DIR, hand=hand),
                out_learning_curve=[paths.work_path(out_root, t, hand=hand) for t in
                                    (paths.EVAL_LEARNING_CURVE_CSV, paths.EVAL_LEARNING_CURVE_PNG)]
                if cfg["evaluate"].get("train_sizes") is not None else None)
            summaries.append(summary)
    rows = synthesis.write_report(summaries, paths.work_path(out_root, paths.EVAL_SUMMARY_CSV),
                                  paths.work_path(out_root, paths.EVAL_SUMMARY_MD))
    print(synthesis.markdown_table(rows))
    print(f"\nwrote {paths.work_path(out_root, paths.EVAL_SUMMARY_MD)}")
    return 0


if __name__ == "__main__":
    run_main(main)
