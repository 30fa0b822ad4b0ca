"""Entry points of the benchmark: ``python -m dexdata.policy <step> ...`` (one per rule of
rules/benchmark.smk; docs/benchmark.md).

A step imports only its own stage module: ``observations`` and ``evaluate``
:mod:`dexdata.policy.stage_envs` (the environments: ManiSkill, SAPIEN, warp), ``train``
:mod:`dexdata.policy.stage` (torch, no environment), ``report`` :mod:`dexdata.policy.report`
(pyarrow and matplotlib, no torch), so the training and report jobs do not pay ManiSkill's import (tests/unit/policy/test_policy_main.py)."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device, visible_cuda_ids

RELEASE = Opt("path", "the release folder (benchmark.release)")
TASK = Opt("str", "lift | articulation (the rule's wildcard)", rule=True)
HAND = Opt("str", "the hand (the rule's wildcard)", rule=True)
SEED = Opt("int", "the config's seed")
THREADS = Opt("int", "torch CPU threads (the rule's threads)", default=1, rule=True)

COMMANDS = {
    "observations": Command("a release's training demonstrations as the benchmark env observes them", {
        "release": RELEASE, "task": TASK, "hand": HAND,
        "num_points": Opt("int", "benchmark.network.num_points"),
        "split_seed": Opt("int", "benchmark.split_seed (the envs' held-out test_seen draw)"),
        "out": Opt("path", "observation table (Parquet)", rule=True),
    }),
    "train": Command("train one policy on a fraction of the training demonstrations", {
        "observations": Opt("path", rule=True),
        "release": RELEASE, "task": TASK, "hand": HAND,
        "policy": Opt("str", "bc_pointnet | dexsimple (the rule's wildcard)", rule=True),
        "fraction": Opt("float", "share of the training demonstrations (the rule's wildcard)", rule=True),
        "network": Opt("value", "benchmark.network"),
        "train": Opt("value", "benchmark.train"),
        "seed": SEED,
        "threads": THREADS,
        "out": Opt("path", "checkpoint", rule=True),
        "curves_csv": Opt("path", rule=True),
        "curves_png": Opt("path", rule=True),
    }),
    "evaluate": Command("closed-loop episodes of one checkpoint in the benchmark env", {
        "model": Opt("path", "checkpoint", rule=True),
        "release": RELEASE, "task": TASK, "hand": HAND,
        "splits": Opt("strs", "benchmark.splits"),
        "episodes": Opt("int", "benchmark.episodes (per split)"),
        "seed": SEED,
        "split_seed": Opt("int", "benchmark.split_seed (the envs' held-out test_seen draw)"),
        "temporal_decay": Opt("float", "benchmark.temporal_decay (ACT's m)"),
        "backend": Opt("str", "benchmark.backend: sapien (the envs, the reference) | mujoco | mjwarp (batched)",
                       default="sapien"),
        "threads": THREADS,
        "out": Opt("path", "episodes (Parquet)", rule=True),
    }),
    "report": Command("every run's success rates: results table, Markdown, scaling curve", {
        "episodes": Opt("paths+", "benchmark/<task>/<hand>/<policy>/data-<fraction>/episodes.parquet", rule=True),
        "out": Opt("path", "benchmark/results.parquet", rule=True),
        "md": Opt("path", rule=True),
        "scaling_png": Opt("path", rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.policy", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step in ("observations", "evaluate"):
        from dexdata.policy import stage_envs as stage
    elif args.step == "train":
        from dexdata.policy import stage
    else:
        from dexdata.policy import report as stage

    if args.step == "observations":
        result = stage.write_observations(args.release, args.task, args.hand, args.num_points, args.split_seed,
                                          args.out)
    elif args.step == "train":
        result = stage.train(args.observations, args.release, args.task, args.hand, args.policy, args.fraction,
                             args.network, args.train, args.seed, args.threads, args.out, args.curves_csv,
                             args.curves_png)
    elif args.step == "evaluate":
        # MuJoCo Warp steps on warp's current device: a CUDA device of the job's own where one is visible
        gpu = args.backend == "mjwarp" and bool(visible_cuda_ids())
        with lease_device("cuda" if gpu else "cpu"):
            result = stage.evaluate(args.model, args.release, args.task, args.hand, args.splits, args.episodes,
                                    args.seed, args.split_seed, args.temporal_decay, args.threads, args.out,
                                    args.backend)
    else:
        result = len(stage.write_results(args.episodes, args.out, args.md, args.scaling_png))
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
