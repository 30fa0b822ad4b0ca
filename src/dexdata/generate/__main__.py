"""Entry points of the generate stage: ``python -m dexdata.generate <step> ...`` (one per rule)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.generate")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("seed-dataset", help="round 0: the seed grasps whose lift succeeded in the simulator")
    s.add_argument("--hand-dir", type=Path, required=True, help="assets/hands/<hand>")
    s.add_argument("--seed-grasps", type=Path, nargs="*", default=[], help="seed/<hand>/<shard>.parquet")
    s.add_argument("--trajectories", type=Path, nargs="*", default=[], help="trajectories/<hand>/<shard>.parquet")
    s.add_argument("--results", type=Path, nargs="*", default=[], help="simulate/<hand>/<shard>.parquet")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)

    s = sub.add_parser("train", help="train DexSimple on round r-1's dataset")
    s.add_argument("--hand-dir", type=Path, required=True)
    s.add_argument("--dataset", type=Path, required=True)
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--model", type=json_arg, required=True, help="generate.model (JSON)")
    s.add_argument("--train", type=json_arg, required=True, help="generate.train (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--round", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--out", type=Path, required=True, help="checkpoint")
    s.add_argument("--curves-csv", type=Path, required=True)
    s.add_argument("--curves-png", type=Path, required=True)
    s.add_argument("--threads", type=int, default=1, help="torch CPU threads (the rule's threads)")

    s = sub.add_parser("propose", help="debiased DexSimple proposals, post-optimised")
    s.add_argument("--hand-dir", type=Path, required=True)
    s.add_argument("--checkpoint", type=Path, required=True)
    s.add_argument("--dataset", type=Path, required=True)
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--grasp", type=json_arg, required=True, help="the grasp block (JSON): scenes, max_dist_m")
    s.add_argument("--generate", type=json_arg, required=True, help="generate block without rounds (JSON)")
    s.add_argument("--threads", type=int, default=1, help="torch CPU threads (the rule's threads)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--round", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)

    s = sub.add_parser("merge", help="round r = round r-1 + the new successes, rebalanced")
    s.add_argument("--hand-dir", type=Path, required=True)
    s.add_argument("--previous", type=Path, required=True)
    s.add_argument("--proposals", type=Path, required=True)
    s.add_argument("--trajectories", type=Path, nargs="+", required=True, help="the round's trajectory shards")
    s.add_argument("--results", type=Path, nargs="+", required=True, help="their simulator labels, same order")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--generate", type=json_arg, required=True)
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--round", type=int, required=True)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)

    s = sub.add_parser("summary", help="per round and hand counts, success rates, entropy; debias figures")
    s.add_argument("--hand-dirs", type=Path, nargs="+", required=True)
    s.add_argument("--datasets", type=Path, nargs="+", required=True)
    s.add_argument("--round-summaries", type=Path, nargs="*", default=[])
    s.add_argument("--proposal-summaries", type=Path, nargs="*", default=[])
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--csv", type=Path, required=True)
    s.add_argument("--report-dir", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.generate import stage
    from dexdata.kernels_setup import init_warp

    init_warp(getattr(args, "kernel_cache", None))  # sphere centres of the losses and energies are warp kernels
    if getattr(args, "threads", None):
        import torch

        torch.set_num_threads(max(1, args.threads))  # small CPU batches run faster on one thread per job
    if args.step == "seed-dataset":
        result = stage.seed_dataset(args.hand_dir, args.seed_grasps, args.trajectories, args.results,
                                    args.object_dirs, args.out, args.summary)
    elif args.step == "train":
        result = stage.train_round(args.hand_dir, args.dataset, args.object_dirs, args.model, args.train, args.seed,
                                   args.round, args.device, args.out, args.curves_csv, args.curves_png)
    elif args.step == "propose":
        result = stage.propose_round(args.hand_dir, args.checkpoint, args.dataset, args.object_dirs, args.grasp,
                                     args.generate, args.seed, args.round, args.device, args.out, args.summary)
    elif args.step == "merge":
        result = stage.merge_round(args.hand_dir, args.previous, args.proposals, args.trajectories, args.results,
                                   args.object_dirs, args.generate, args.seed, args.round, args.out, args.summary)
    else:
        result = stage.summarise_rounds(args.hand_dirs, args.datasets, args.round_summaries,
                                        args.proposal_summaries, args.object_dirs, args.out, args.csv,
                                        args.report_dir)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
