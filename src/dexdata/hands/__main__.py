"""Entry points of the asset stage's hand steps: ``python -m dexdata.hands <step> ...``."""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging


OUT = Opt("path", "the step's output folder", rule=True)
MODEL_DIR = Opt("path", "the hand's model/ folder", rule=True)
# the steps that launch warp kernels (surface sampling, mesh queries) declare it: warp is initialised
# with the job's kernel cache before such a step runs, never lazily by its first launch (warp's default)
KERNEL_CACHE = Opt("path", "warp kernel cache folder", default=None)

COMMANDS = {
    "model": Command("parse a hand and write its simulation URDFs", {
        "name": Opt("str", "the hand's name", rule=True),
        "entry": Opt("value", "the hands.registry entry (its model keys)"),
        "base_dir": Opt("path", "folder relative descriptions are relative to"),
        "out": OUT,
    }),
    "spheres": Command("collision spheres per link", {
        "model_dir": MODEL_DIR,
        "spheres": Opt("value", "hands.spheres, per_link from the hand's entry"),
        "seed": Opt("int"),
        "kernel_cache": KERNEL_CACHE,
        "out": OUT,
    }),
    "contacts": Command("contact candidates per link", {
        "model_dir": MODEL_DIR,
        "contacts": Opt("value", "hands.contacts"),
        "seed": Opt("int"),
        "kernel_cache": KERNEL_CACHE,
        "out": OUT,
    }),
    "index": Command("the hands table", {
        "hands": Opt("strs", "hands.build", default=[]),
        "licenses": Opt("value", "hand -> license", default={}),
        "model_dirs": Opt("paths", default=[], rule=True),
        "spheres_dirs": Opt("paths", default=[], rule=True),
        "contacts_dirs": Opt("paths", default=[], rule=True),
        "rejected": Opt("value", "hand -> {description, reason}: hands skipped by hands.on_invalid: skip",
                        default={}),
        "out": Opt("path", rule=True),
        "rejects_out": Opt("path", "the hand rejects table", default=None, rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.hands", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "index":  # tables and JSON of the built folders: no torch, warp or trimesh
        from dexdata.hands.index import build_hands_index

        result = build_hands_index(args.hands, args.licenses, args.model_dirs, args.spheres_dirs,
                                   args.contacts_dirs, args.out, args.rejected, args.rejects_out)
        log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str))
        return 0
    from dexdata.hands import stage as hand_stage
    from dexdata.kernels_setup import init_warp

    if "kernel_cache" in COMMANDS[args.step].options:
        init_warp(args.kernel_cache)
    if args.step == "model":
        result = hand_stage.build_hand_model(args.name, args.entry, args.base_dir, args.out)
    elif args.step == "spheres":
        result = hand_stage.build_hand_spheres(args.model_dir, args.spheres, args.seed, args.out)
    else:
        result = hand_stage.build_hand_contacts(args.model_dir, args.contacts, args.seed, args.out)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str))
    return 0


if __name__ == "__main__":
    run_main(main)
