"""Entry points of the seed stage: ``python -m dexdata.seed <step> ...`` (lift seed grasps, articulation key poses, the summary)."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging
from dexdata.devices import lease_device


COMMANDS = {
    "seed": Command("optimise seed grasps for one hand and one shard of objects", {
        "hand_dir": Opt("path", "assets/hands/<hand>"),
        "object_dirs": Opt("paths", "assets/objects/<id> of the shard", default=[]),
        "grasp": Opt("value", "the grasp block but shard_size"),
        "seed": Opt("int"),
        "device": Opt("str", default="cpu"),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "workdir": Opt("path", "the work folder as the job sees it"),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
        "sim": Opt("value", "objects.sim: simulator parameters", default={}),
        "backend": Opt("str", "simulate.backend: the physics backend of the grasp test", default="sapien"),
        "engine_options": Opt("value", "the engines' options: simulate.mujoco for mujoco and mjwarp (physics.engine_options)",
                              default={}),
    }),
    "articulation": Command("key poses of one hand on every articulated object", {
        "hand_dir": Opt("path", "assets/hands/<hand>"),
        "object_dirs": Opt("paths", "assets/articulated/<id>", default=[]),
        "articulation": Opt("value", "the articulation block but objects and opening"),
        "seed": Opt("int"),
        "device": Opt("str", default="cpu"),
        "kernel_cache": Opt("path", "warp kernel cache folder", default=None),
        "out": Opt("path", rule=True),
        "summary": Opt("path", default=None, rule=True),
    }),
    "summary": Command("combine the shard summaries", {
        "summaries": Opt("paths", default=[], rule=True),
        "out": Opt("path", rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.seed", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "seed":
        from dexdata.seed.stage import run_seed_shard
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        with lease_device(args.device) as device:
            result = run_seed_shard(args.hand_dir, args.object_dirs, args.grasp, args.seed, device, args.out,
                                    args.workdir, args.summary, sim_cfg=args.sim, backend=args.backend,
                                    engine_options=args.engine_options)
    elif args.step == "articulation":
        from dexdata.seed.stage import run_articulation_seed
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        with lease_device(args.device) as device:
            result = run_articulation_seed(args.hand_dir, args.object_dirs, args.articulation, args.seed, device,
                                           args.out, args.summary)
    else:
        from dexdata.seed.summary import combine_summaries

        result = combine_summaries(args.summaries, args.out)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
