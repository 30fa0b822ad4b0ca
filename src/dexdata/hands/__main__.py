"""Entry points of the asset stage's hand steps: ``python -m dexdata.hands <step> ...``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.hands")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("model", help="parse a hand and write its simulation URDFs")
    s.add_argument("--name", required=True)
    s.add_argument("--entry", type=json_arg, required=True, help="the hands.registry entry (JSON)")
    s.add_argument("--base-dir", type=Path, required=True, help="folder relative descriptions are relative to")
    s.add_argument("--out", type=Path, required=True)
    for step, key in (("spheres", "--spheres"), ("contacts", "--contacts")):
        s = sub.add_parser(step)
        s.add_argument("--model-dir", type=Path, required=True)
        s.add_argument(key, type=json_arg, required=True, help=f"hands.{step} (JSON)")
        s.add_argument("--seed", type=int, required=True)
        s.add_argument("--kernel-cache", type=Path, default=None, help="warp kernel cache folder")
        s.add_argument("--out", type=Path, required=True)
    s = sub.add_parser("index", help="the hands table")
    s.add_argument("--hands", nargs="*", default=[])
    s.add_argument("--licenses", type=json_arg, default={})
    s.add_argument("--model-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--spheres-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--contacts-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--out", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    from dexdata.hands import build

    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "model":
        result = build.build_hand_model(args.name, args.entry, args.base_dir, args.out)
    elif args.step == "spheres":
        from dexdata.kernels_setup import init_warp

        init_warp(args.kernel_cache)
        result = build.build_hand_spheres(args.model_dir, args.spheres, args.seed, args.out)
    elif args.step == "contacts":
        result = build.build_hand_contacts(args.model_dir, args.contacts, args.seed, args.out)
    else:
        result = build.build_hands_index(args.hands, args.licenses, args.model_dirs, args.spheres_dirs,
                                         args.contacts_dirs, args.out)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str))
    return 0


if __name__ == "__main__":
    run_main(main)
