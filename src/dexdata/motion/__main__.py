"""Entry point of the trajectories stage: ``python -m dexdata.motion plan ...``."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device


COMMANDS = {
    "plan": Command("a lift trajectory for every seed grasp of one hand and shard", {
        "hand_dir": Opt("path", "assets/hands/<hand>"),
        "seed_grasps": Opt("path", "seed/<hand>/<shard>.parquet", rule=True),
        "object_dirs": Opt("paths", "assets/objects/<id> of the shard", default=[]),
        "scene": Opt("str", "grasp.scene"),
        "scales": Opt("numbers", "grasp.scales"),
        "poses_per_scale": Opt("int", "grasp.poses_per_scale"),
        "lift": Opt("value", "trajectories.lift"),
        "seed": Opt("int"),
        "device": Opt("str", default="cpu"),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "only_given_objects": Opt("bool", "plan only the grasps of --object-dirs' objects (a shard of a round's"
                                          " proposals)", default=False),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "articulation": Command("an opening trajectory for every articulation key pose of one hand", {
        "hand_dir": Opt("path"),
        "seed_grasps": Opt("path", "articulation/seed/<hand>.parquet", rule=True),
        "object_dirs": Opt("paths", "assets/articulated/<id>", default=[]),
        "lift": Opt("value", "trajectories.lift"),
        "opening": Opt("value", "articulation.opening"),
        "seed": Opt("int"),
        "device": Opt("str", default="cpu"),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.motion", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.kernels_setup import init_warp
    from dexdata.motion.stage import run_articulation_trajectories, run_trajectory_shard

    init_warp(args.kernel_cache)
    traj_cfg = {"lift": args.lift}
    with lease_device(args.device) as device:
        if args.step == "plan":
            grasp_cfg = {"poses_per_scale": args.poses_per_scale, "scales": args.scales, "scene": args.scene}
            result = run_trajectory_shard(args.hand_dir, args.seed_grasps, args.object_dirs, grasp_cfg,
                                          traj_cfg, args.seed, device, args.out, args.summary,
                                          only_given_objects=args.only_given_objects)
        else:
            result = run_articulation_trajectories(args.hand_dir, args.seed_grasps, args.object_dirs, traj_cfg,
                                                   {"opening": args.opening}, args.seed, device, args.out,
                                                   args.summary)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
