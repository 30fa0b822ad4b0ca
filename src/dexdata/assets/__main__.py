"""Entry points of the asset stage's object steps: ``python -m dexdata.assets <step> ...``.

Rules in ``rules/assets.smk`` call these; each step's arguments are paths plus JSON slices of
the validated config.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.assets")
    sub = p.add_subparsers(dest="step", required=True)

    s = sub.add_parser("prepare", help="load, repair and normalise one object")
    s.add_argument("--spec", type=json_arg, required=True, help="the object's spec (JSON)")
    s.add_argument("--repair", type=json_arg, required=True, help="objects.repair (JSON)")
    s.add_argument("--out", type=Path, required=True)

    s = sub.add_parser("decompose", help="CoACD convex decomposition")
    s.add_argument("--prepared", type=Path, required=True)
    s.add_argument("--coacd", type=json_arg, required=True, help="objects.coacd (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True)

    s = sub.add_parser("points", help="surface point cloud with normals")
    s.add_argument("--prepared", type=Path, required=True)
    s.add_argument("--points", type=json_arg, required=True, help="objects.point_cloud (JSON)")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True)

    s = sub.add_parser("stable", help="resting poses checked in SAPIEN")
    s.add_argument("--prepared", type=Path, required=True)
    s.add_argument("--coacd-dir", type=Path, required=True)
    s.add_argument("--scales", type=json_arg, required=True)
    s.add_argument("--stable", type=json_arg, required=True, help="objects.stable_poses (JSON)")
    s.add_argument("--sim", type=json_arg, required=True, help="objects.sim (JSON)")
    s.add_argument("--out", type=Path, required=True)

    s = sub.add_parser("articulated", help="write one articulated object (procedural, or a PartNet-Mobility folder)")
    s.add_argument("--family", default=None, help="a procedural family")
    s.add_argument("--partnet", type=Path, default=None, help="a PartNet-Mobility style folder (mobility.urdf)")
    s.add_argument("--joint", default=None, help="with --partnet: the interactable joint (default: the first movable)")
    s.add_argument("--target-extent-m", type=float, default=None, help="with --partnet: rescale to this largest side")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True)

    s = sub.add_parser("index", help="the objects, rejects and stable-pose tables")
    s.add_argument("--stable-dirs", type=Path, nargs="*", default=[],
                   help="every object's stable/ folder (their parents are the object folders)")
    s.add_argument("--workdir", type=Path, default=None,
                   help="folder the tables' paths are relative to (default: two levels above --objects-out,"
                        " i.e. the work folder for the standard layout)")
    s.add_argument("--scales", type=json_arg, required=True)
    s.add_argument("--test-fraction", type=float, required=True)
    s.add_argument("--density", type=float, required=True)
    s.add_argument("--objects-out", type=Path, required=True)
    s.add_argument("--rejects-out", type=Path, required=True)
    s.add_argument("--poses-out", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    from dexdata.assets import steps
    from dexdata.objects.sources import ObjectSpec

    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "prepare":
        status = steps.prepare_object(ObjectSpec.from_dict(args.spec), args.repair, args.out)
    elif args.step == "decompose":
        status = steps.decompose_object(args.prepared, args.coacd, args.seed, args.out)
    elif args.step == "points":
        status = steps.sample_object_points(args.prepared, args.points, args.seed, args.out)
    elif args.step == "articulated":
        from dexdata.objects.articulated import ingest_partnet, write_articulated

        if (args.family is None) == (args.partnet is None):
            raise ValueError("articulated: give exactly one of --family and --partnet")
        if args.partnet is not None:
            status = ingest_partnet(args.partnet, args.out, joint_name=args.joint,
                                    target_extent_m=args.target_extent_m, seed=args.seed)
        else:
            status = write_articulated(args.family, args.seed, args.out)
    elif args.step == "stable":
        status = steps.check_object_poses(args.prepared, args.coacd_dir, args.scales, args.stable,
                                          args.sim, args.out)
    else:
        from dexdata.assets.index import build_index

        status = build_index(
            [d.parent for d in args.stable_dirs], args.workdir or args.objects_out.resolve().parents[1], args.scales, args.test_fraction,
            args.density, args.objects_out, args.rejects_out, args.poses_out,
        )
    log.info("%s: %s", args.step, json.dumps(status, sort_keys=True, default=str)[:2000])
    return 0


if __name__ == "__main__":
    run_main(main)
