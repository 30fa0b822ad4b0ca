"""Entry points of the simulate stage: ``python -m dexdata.sim <step> ...``."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device, visible_cuda_ids
from dexdata.physics.registry import engines_of


COMMANDS = {
    "simulate": Command("label the trajectories of one hand and shard in physics", {
        "hand_dir": Opt("path", "assets/hands/<hand>"),
        "trajectories": Opt("path", "trajectories/<hand>/<shard>.parquet", rule=True),
        "object_dirs": Opt("paths", "assets/objects/<id> of the shard", default=[]),
        "rollout": Opt("value", "simulate.rollout: the rollout core"),
        "lift": Opt("value", "simulate.lift: the lift verdict"),
        "sim": Opt("value", "objects.sim: simulator parameters", default={}),
        "backend": Opt("str", "simulate.backend: the physics backend", default="sapien"),
        "require": Opt("strs", "simulate.require: engines whose verdicts must all say success", default=[]),
        "engine_options": Opt("value", "the engines' options: simulate.mujoco for mujoco and mjwarp (physics.engine_options)",
                              default={}),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "articulation": Command("label one hand's articulation trajectories in physics", {
        "hand_dir": Opt("path"),
        "trajectories": Opt("path", "articulation/trajectories/<hand>.parquet", rule=True),
        "object_dirs": Opt("paths", "assets/articulated/<id>", default=[]),
        "rollout": Opt("value", "simulate.rollout: the rollout core"),
        "sim": Opt("value", "objects.sim: simulator parameters", default={}),
        "backend": Opt("str", "simulate.backend: the physics backend", default="sapien"),
        "require": Opt("strs", "simulate.require: engines whose verdicts must all say success", default=[]),
        "engine_options": Opt("value", "the engines' options: simulate.mujoco for mujoco and mjwarp (physics.engine_options)",
                              default={}),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "summary": Command("combine the shard summaries", {
        "summaries": Opt("paths", default=[], rule=True),
        "out": Opt("path", rule=True),
    }),
    "preview": Command("PNG of a few trajectories of one hand", {
        "hand_dir": Opt("path"),
        "trajectories": Opt("paths+", rule=True),
        "results": Opt("paths+", rule=True),
        "object_dirs": Opt("paths", default=[]),
        "scene": Opt("str", "grasp.scene"),
        "scales": Opt("numbers", "grasp.scales"),
        "poses_per_scale": Opt("int", "grasp.poses_per_scale"),
        "reach_frames": Opt("int", "trajectories.lift.reach_frames"),
        "preview_count": Opt("int", "simulate.preview_count: trajectories in the figure", default=3),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "out": Opt("path", rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.sim", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    from dexdata.sim import stage

    if args.step == "simulate":
        # MuJoCo Warp steps on warp's current device: a CUDA device of the job's own where one is visible
        gpu = "mjwarp" in engines_of(args.backend, args.require) and bool(visible_cuda_ids())
        with lease_device("cuda" if gpu else "cpu"):
            result = stage.simulate_shard(args.hand_dir, args.trajectories, args.object_dirs,
                                          {"lift": args.lift, "rollout": args.rollout}, args.out, args.summary,
                                          args.sim, backend=args.backend, require=args.require,
                                          engine_options=args.engine_options)
    elif args.step == "articulation":
        gpu = "mjwarp" in engines_of(args.backend, args.require) and bool(visible_cuda_ids())
        with lease_device("cuda" if gpu else "cpu"):
            result = stage.simulate_articulation_trajectories(args.hand_dir, args.trajectories, args.object_dirs,
                                                              {"rollout": args.rollout}, args.out, args.summary,
                                                              args.sim, backend=args.backend, require=args.require,
                                                              engine_options=args.engine_options)
    elif args.step == "summary":
        result = stage.combine_simulate_summaries(args.summaries, args.out)
    else:
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)  # the hand's sphere centres come from a warp kernel
        if len(args.trajectories) != len(args.results):
            raise ValueError("preview: give one --results table per --trajectories table")
        grasp_cfg = {"poses_per_scale": args.poses_per_scale, "scales": args.scales, "scene": args.scene}
        result = str(stage.preview(args.hand_dir, args.trajectories, args.results, args.object_dirs, grasp_cfg,
                                   args.reach_frames, args.preview_count, args.out))
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
