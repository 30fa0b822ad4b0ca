"""Entry point of the trajectories stage: ``python -m dexdata.motion plan ...``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.motion")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("plan", help="a lift trajectory for every seed grasp of one hand and shard")
    s.add_argument("--hand-dir", type=Path, required=True, help="assets/hands/<hand>")
    s.add_argument("--seed-grasps", type=Path, required=True, help="seed/<hand>/<shard>.parquet")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[], help="assets/objects/<id> of the shard")
    s.add_argument("--grasp", type=json_arg, required=True, help="the grasp config block (JSON)")
    s.add_argument("--trajectories", type=json_arg, required=True, help="the trajectories config block (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--only-given-objects", action="store_true",
                   help="plan only the grasps of --object-dirs' objects (a shard of a round's proposals)")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)
    s = sub.add_parser("articulation", help="an opening trajectory for every articulation key pose of one hand")
    s.add_argument("--hand-dir", type=Path, required=True)
    s.add_argument("--seed-grasps", type=Path, required=True, help="articulation/seed/<hand>.parquet")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[], help="assets/articulated/<id>")
    s.add_argument("--trajectories", type=json_arg, required=True)
    s.add_argument("--articulation", type=json_arg, required=True)
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.kernels_setup import init_warp
    from dexdata.motion.stage import run_articulation_trajectories, run_trajectory_shard

    init_warp(args.kernel_cache)
    if args.step == "plan":
        result = run_trajectory_shard(args.hand_dir, args.seed_grasps, args.object_dirs, args.grasp,
                                      args.trajectories, args.seed, args.device, args.out, args.summary,
                                      only_given_objects=args.only_given_objects)
    else:
        result = run_articulation_trajectories(args.hand_dir, args.seed_grasps, args.object_dirs, args.trajectories,
                                               args.articulation, args.seed, args.device, args.out, args.summary)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
