"""Entry points of the seed stage: ``python -m dexdata.seed <step> ...`` (lift seed grasps, articulation key poses, the summary)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.seed")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("seed", help="optimise seed grasps for one hand and one shard of objects")
    s.add_argument("--hand-dir", type=Path, required=True, help="assets/hands/<hand>")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[], help="assets/objects/<id> of the shard")
    s.add_argument("--grasp", type=json_arg, required=True, help="the grasp config block (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--workdir", type=Path, required=True)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)
    s.add_argument("--sim", type=json_arg, default={}, help="objects.sim (JSON): simulator parameters")
    s = sub.add_parser("articulation", help="key poses of one hand on every articulated object")
    s.add_argument("--hand-dir", type=Path, required=True, help="assets/hands/<hand>")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[], help="assets/articulated/<id>")
    s.add_argument("--articulation", type=json_arg, required=True, help="the articulation config block (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--device", default="cpu")
    s.add_argument("--kernel-cache", type=Path, default=None)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--summary", type=Path, default=None)
    s = sub.add_parser("summary", help="combine the shard summaries")
    s.add_argument("--summaries", type=Path, nargs="*", default=[])
    s.add_argument("--out", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "seed":
        from dexdata.seed.stage import run_seed_shard
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        result = run_seed_shard(args.hand_dir, args.object_dirs, args.grasp, args.seed, args.device, args.out,
                                args.workdir, args.summary, sim_cfg=args.sim)
    elif args.step == "articulation":
        from dexdata.seed.stage import run_articulation_seed
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        result = run_articulation_seed(args.hand_dir, args.object_dirs, args.articulation, args.seed, args.device,
                                       args.out, args.summary)
    else:
        from dexdata.seed.summary import combine_summaries

        result = combine_summaries(args.summaries, args.out)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
