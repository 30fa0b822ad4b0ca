"""Entry points of the asset stage's object steps: ``python -m dexdata.assets <step> ...``.

Rules in ``rules/assets.smk`` call these; COMMANDS declares each step's options once (the rules'
params and shell lines follow it, tests/dag/test_cli.py checks them).
"""

from __future__ import annotations

import argparse
import json

from dexdata.cli_util import Command, Opt, build_parser, run_main, setup_logging


OUT = Opt("path", "the step's output folder", rule=True)
PREPARED = Opt("path", "the object's prepared/ folder", rule=True)

COMMANDS = {
    "prepare": Command("load, repair and normalise one object", {
        "spec": Opt("value", "the object's spec"),
        "repair": Opt("value", "objects.repair"),
        "out": OUT,
    }),
    "decompose": Command("CoACD convex decomposition", {
        "prepared": PREPARED,
        "coacd": Opt("value", "objects.coacd"),
        "seed": Opt("int"),
        "out": OUT,
    }),
    "points": Command("surface point cloud with normals", {
        "prepared": PREPARED,
        "points": Opt("value", "objects.point_cloud"),
        "seed": Opt("int"),
        "out": OUT,
    }),
    "stable": Command("resting poses checked in physics", {
        "prepared": PREPARED,
        "coacd_dir": Opt("path", "the object's coacd/ folder", rule=True),
        "scales": Opt("numbers", "objects.scales"),
        "stable": Opt("value", "objects.stable_poses"),
        "sim": Opt("value", "objects.sim"),
        "backend": Opt("str", "simulate.backend: the physics backend", default="sapien"),
        "engine_options": Opt("value", "the engines' options: simulate.mujoco for mujoco and mjwarp (physics.engine_options)",
                              default={}),
        "out": OUT,
    }),
    "articulated": Command("write one articulated object (procedural, or a PartNet-Mobility folder)", {
        "family": Opt("str", "a procedural family", default=None),
        "partnet": Opt("path", "a PartNet-Mobility style folder (mobility.urdf)", default=None),
        "joint": Opt("str", "with --partnet: the interactable joint (default: the first movable)", default=None),
        "target_extent_m": Opt("float", "with --partnet: rescale to this largest side", default=None),
        "seed": Opt("int"),
        "out": OUT,
    }),
    "index": Command("the objects, rejects and stable-pose tables", {
        "stable_dirs": Opt("paths", "every object's stable/ folder (their parents are the object folders)",
                           default=[]),
        "workdir": Opt("path", "folder the tables' paths are relative to (default: two levels above"
                               " --objects-out, i.e. the work folder for the standard layout)", default=None,
                       rule=True),
        "scales": Opt("numbers", "objects.scales"),
        "test_fraction": Opt("float", "objects.test_fraction"),
        "density": Opt("float", "objects.density_kg_m3"),
        "min_thickness": Opt("float", "objects.min_thickness_m"),
        "skipped": Opt("value", "the sources' entries that are not objects (source path -> object_id,"
                                " reason): reject rows of stage source", default=None),
        "splits": Opt("value", "object id -> train | test for the objects of sources that set split"
                               " (the others: test_fraction)", default=None),
        "objects_out": Opt("path", rule=True),
        "rejects_out": Opt("path", rule=True),
        "poses_out": Opt("path", rule=True),
    }),
}


def _parser() -> argparse.ArgumentParser:
    return build_parser("python -m dexdata.assets", COMMANDS)


def main(argv: list[str] | None = None) -> int:
    from dexdata.assets import stage as asset_stage
    from dexdata.objects.sources import ObjectSpec

    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "prepare":
        status = asset_stage.prepare_object(ObjectSpec.from_dict(args.spec), args.repair, args.out)
    elif args.step == "decompose":
        status = asset_stage.decompose_object(args.prepared, args.coacd, args.seed, args.out)
    elif args.step == "points":
        status = asset_stage.sample_object_points(args.prepared, args.points, args.seed, args.out)
    elif args.step == "articulated":
        from dexdata.objects.articulated import ingest_partnet, write_articulated

        if (args.family is None) == (args.partnet is None):
            raise ValueError("articulated: give exactly one of --family and --partnet")
        if args.partnet is not None:
            status = ingest_partnet(args.partnet, args.out, joint_name=args.joint,
                                    target_extent_m=args.target_extent_m, seed=args.seed)
        else:
            status = write_articulated(args.family, args.seed, args.out)
    elif args.step == "stable":  # the one step that imports physics (torch, warp, the engine)
        from dexdata.assets.stable import check_object_poses

        status = check_object_poses(args.prepared, args.coacd_dir, args.scales, args.stable, args.sim, args.out,
                                    backend=args.backend, engine_options=args.engine_options)
    else:
        from dexdata.assets.index import build_index

        status = build_index(
            [d.parent for d in args.stable_dirs], args.workdir or args.objects_out.resolve().parents[1], args.scales, args.test_fraction,
            args.density, args.objects_out, args.rejects_out, args.poses_out,
            min_thickness_m=args.min_thickness, skipped=args.skipped, forced_splits=args.splits,
        )
    log.info("%s: %s", args.step, json.dumps(status, sort_keys=True, default=str)[:2000])
    return 0


if __name__ == "__main__":
    run_main(main)
