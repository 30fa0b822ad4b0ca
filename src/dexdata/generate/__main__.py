"""Entry points of the generate stage: ``python -m dexdata.generate <step> ...`` (one per rule)."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device


HAND_DIR = Opt("path", "assets/hands/<hand>")
OBJECT_DIRS = Opt("paths", "assets/objects/<id>", default=[])
KERNEL_CACHE = Opt("path", "warp kernel cache folder", default=None)
THREADS = Opt("int", "torch CPU threads (the rule's threads)", default=1, rule=True)
ROUND = Opt("int", "the round (the rule's wildcard)", rule=True)
ARTI_DIRS = Opt("paths", "assets/articulated/<id>", default=[])
ARTI_POINTS = Opt("int", "generate.articulation.num_points")

COMMANDS = {
    "seed-dataset": Command("round 0: the seed grasps whose lift succeeded in the simulator", {
        "hand_dir": HAND_DIR,
        "seed_grasps": Opt("paths", "seed/<hand>/<shard>.parquet", default=[], rule=True),
        "trajectories": Opt("paths", "trajectories/<hand>/<shard>.parquet", default=[], rule=True),
        "results": Opt("paths", "simulate/<hand>/<shard>.parquet", default=[], rule=True),
        "object_dirs": OBJECT_DIRS,
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "train": Command("train DexSimple on round r-1's dataset", {
        "hand_dir": HAND_DIR,
        "dataset": Opt("path", rule=True),
        "object_dirs": OBJECT_DIRS,
        "model": Opt("value", "generate.model"),
        "train": Opt("value", "generate.train"),
        "seed": Opt("int"),
        "round": ROUND,
        "device": Opt("str", default="cpu"),
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", "checkpoint", rule=True),
        "curves_csv": Opt("path", rule=True),
        "curves_png": Opt("path", rule=True),
        "threads": THREADS,
    }),
    "propose": Command("debiased DexSimple proposals, post-optimised", {
        "hand_dir": HAND_DIR,
        "checkpoint": Opt("path", rule=True),
        "dataset": Opt("path", rule=True),
        "object_dirs": OBJECT_DIRS,
        "scene": Opt("str", "grasp.scene"),
        "scales": Opt("numbers", "grasp.scales"),
        "poses_per_scale": Opt("int", "grasp.poses_per_scale"),
        "max_dist_m": Opt("value", "grasp.max_dist_m"),
        "scaling_ratio": Opt("value", "generate.scaling_ratio"),
        "max_proposals": Opt("value", "generate.max_proposals (None: no cap)"),
        "debias": Opt("value", "generate.debias"),
        "post_opt": Opt("value", "generate.post_opt"),
        "keep": Opt("value", "generate.keep"),
        "threads": THREADS,
        "seed": Opt("int"),
        "round": ROUND,
        "device": Opt("str", default="cpu"),
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "merge": Command("round r = round r-1 + the new successes, rebalanced", {
        "hand_dir": HAND_DIR,
        "previous": Opt("path", rule=True),
        "proposals": Opt("path", rule=True),
        "trajectories": Opt("paths+", "the round's trajectory shards", rule=True),
        "results": Opt("paths+", "their simulator labels, same order", rule=True),
        "object_dirs": OBJECT_DIRS,
        "rebalance": Opt("value", "generate.rebalance"),
        "seed": Opt("int"),
        "round": ROUND,
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "arti-seed-dataset": Command("articulation round 0: the seed key poses whose opening succeeded", {
        "hand_dir": HAND_DIR,
        "seed_grasps": Opt("path", "articulation/seed/<hand>.parquet", rule=True),
        "trajectories": Opt("path", "articulation/trajectories/<hand>.parquet", rule=True),
        "results": Opt("path", "articulation/simulate/<hand>.parquet", rule=True),
        "object_dirs": ARTI_DIRS,
        "num_points": ARTI_POINTS,
        "seed": Opt("int"),
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("paths+", "the round's keys, trajectories and simulate tables", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "arti-train": Command("train DexSimple on articulation round r-1", {
        "hand_dir": HAND_DIR,
        "dataset": Opt("path", "round r-1's keys table", rule=True),
        "object_dirs": ARTI_DIRS,
        "model": Opt("value", "generate.model"),
        "train": Opt("value", "generate.train with generate.articulation.train over it"),
        "num_points": ARTI_POINTS,
        "seed": Opt("int"),
        "round": ROUND,
        "device": Opt("str", default="cpu"),
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", "checkpoint", rule=True),
        "curves_csv": Opt("path", rule=True),
        "curves_png": Opt("path", rule=True),
        "threads": THREADS,
    }),
    "arti-propose": Command("debiased DexSimple articulation proposals, post-optimised with E_tws", {
        "hand_dir": HAND_DIR,
        "checkpoint": Opt("path", rule=True),
        "dataset": Opt("path", "round r-1's keys table", rule=True),
        "object_dirs": ARTI_DIRS,
        "articulation": Opt("value", "the articulation block (weights, keep, num_targets, torque_scale_m)"),
        "scaling_ratio": Opt("value", "generate.scaling_ratio"),
        "block": Opt("value", "generate.articulation"),
        "debias": Opt("value", "generate.debias"),
        "post_opt": Opt("value", "generate.post_opt with generate.articulation.post_opt over it"),
        "threads": THREADS,
        "seed": Opt("int"),
        "round": ROUND,
        "device": Opt("str", default="cpu"),
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "arti-merge": Command("articulation round r = round r-1 + the new successes, capped per object", {
        "hand_dir": HAND_DIR,
        "previous": Opt("paths+", "round r-1's keys, trajectories and simulate tables", rule=True),
        "proposals": Opt("path", rule=True),
        "trajectories": Opt("path", rule=True),
        "results": Opt("path", rule=True),
        "object_dirs": ARTI_DIRS,
        "num_points": ARTI_POINTS,
        "max_per_object": Opt("value", "generate.articulation.max_per_object (None: no cap)"),
        "seed": Opt("int"),
        "round": ROUND,
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("paths+", "the round's keys, trajectories and simulate tables", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "summary": Command("per task, round and hand counts, success rates, entropy; debias figures", {
        "hand_dirs": Opt("paths+"),
        "datasets": Opt("paths+", rule=True),
        "round_summaries": Opt("paths", default=[], rule=True),
        "proposal_summaries": Opt("paths", default=[], rule=True),
        "object_dirs": OBJECT_DIRS,
        "kernel_cache": KERNEL_CACHE,
        "out": Opt("path", rule=True),
        "csv": Opt("path", rule=True),
        "report_dir": Opt("path", rule=True),
        "articulation_keys": Opt("paths", "generate/articulation/<hand>/round-<r>/keys.parquet", default=[],
                                 rule=True),
        "articulation_round_summaries": Opt("paths", default=[], rule=True),
        "articulation_proposal_summaries": Opt("paths", default=[], rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.generate", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.generate import articulation as arti_rounds
    from dexdata.generate import stage
    from dexdata.kernels_setup import init_warp

    # every command declares kernel_cache: sphere centres of the losses and energies, and the hand
    # tables of the datasets, are warp kernels, run from the job's kernel cache
    init_warp(args.kernel_cache)
    if getattr(args, "threads", None):
        import torch

        torch.set_num_threads(max(1, args.threads))  # small CPU batches run faster on one thread per job
    if args.step == "seed-dataset":
        result = stage.seed_dataset(args.hand_dir, args.seed_grasps, args.trajectories, args.results,
                                    args.object_dirs, args.out, args.summary)
    elif args.step == "train":
        with lease_device(args.device) as device:
            result = stage.train_round(args.hand_dir, args.dataset, args.object_dirs, args.model, args.train,
                                       args.seed, args.round, device, args.out, args.curves_csv, args.curves_png)
    elif args.step == "propose":
        grasp_cfg = {"max_dist_m": args.max_dist_m, "poses_per_scale": args.poses_per_scale, "scales": args.scales,
                     "scene": args.scene}
        gen_cfg = {"debias": args.debias, "keep": args.keep, "max_proposals": args.max_proposals,
                   "post_opt": args.post_opt, "scaling_ratio": args.scaling_ratio}
        with lease_device(args.device) as device:
            result = stage.propose_round(args.hand_dir, args.checkpoint, args.dataset, args.object_dirs, grasp_cfg,
                                         gen_cfg, args.seed, args.round, device, args.out, args.summary)
    elif args.step == "merge":
        result = stage.merge_round(args.hand_dir, args.previous, args.proposals, args.trajectories, args.results,
                                   args.object_dirs, {"rebalance": args.rebalance}, args.seed, args.round, args.out,
                                   args.summary)
    elif args.step == "arti-seed-dataset":
        result = arti_rounds.seed_round(args.hand_dir, args.seed_grasps, args.trajectories, args.results,
                                        args.object_dirs, args.num_points, args.seed, args.out, args.summary)
    elif args.step == "arti-train":
        with lease_device(args.device) as device:
            result = arti_rounds.train_round(args.hand_dir, args.dataset, args.object_dirs, args.model, args.train,
                                             args.num_points, args.seed, args.round, device, args.out,
                                             args.curves_csv, args.curves_png)
    elif args.step == "arti-propose":
        gen_cfg = {"articulation": args.block, "debias": args.debias, "post_opt": args.post_opt,
                   "scaling_ratio": args.scaling_ratio}
        with lease_device(args.device) as device:
            result = arti_rounds.propose_round(args.hand_dir, args.checkpoint, args.dataset, args.object_dirs,
                                               args.articulation, gen_cfg, args.seed, args.round, device, args.out,
                                               args.summary)
    elif args.step == "arti-merge":
        result = arti_rounds.merge_round(args.hand_dir, args.previous, args.proposals, args.trajectories,
                                         args.results, args.object_dirs, args.num_points, args.max_per_object,
                                         args.seed, args.round, args.out, args.summary)
    else:
        result = stage.summarise_rounds(args.hand_dirs, args.datasets, args.round_summaries,
                                        args.proposal_summaries, args.object_dirs, args.out, args.csv,
                                        args.report_dir, args.articulation_keys, args.articulation_round_summaries,
                                        args.articulation_proposal_summaries)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
