"""Entry points of the debias step: ``python -m dexdata.debias <step> ...``.

- ``conditions``: a round's successes -> the next round's proposal conditions
  (:func:`dexdata.debias.stage.run_debias`);
- ``report``: before/after figures and statistics over rounds
  (:func:`dexdata.debias.report.write_debias_report`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexdata.cli_util import json_arg, run_main, setup_logging


def _round_arg(text: str) -> tuple[int, list[Path]]:
    """``R=path[,path...]`` -> (R, [paths])."""
    r, sep, rest = text.partition("=")
    try:
        if not sep or not rest:
            raise ValueError
        return int(r), [Path(p) for p in rest.split(",") if p]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROUND=table.parquet[,table.parquet...], got {text!r}") from None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dexdata.debias")
    sub = p.add_subparsers(dest="step", required=True)
    s = sub.add_parser("conditions", help="debiased conditions of the next round's proposals for one hand")
    s.add_argument("--successes", type=Path, nargs="+", required=True, help="grasp tables of the current dataset")
    s.add_argument("--labels", type=Path, nargs="*", default=[],
                   help="simulate tables: when given, only grasps labelled successful count")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[], help="assets/objects/<id> folders")
    s.add_argument("--hand-dir", type=Path, required=True, help="assets/hands/<hand>")
    s.add_argument("--num-proposals", type=int, required=True)
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--round", type=int, required=True, help="the round the proposals are for")
    s.add_argument("--grasp", type=json_arg, required=True, help="the grasp config block (JSON): scales, scene, ...")
    s.add_argument("--debias", type=json_arg, default={}, help="the debias config block (JSON)")
    s.add_argument("--out", type=Path, required=True, help="conditions table (Parquet)")
    s.add_argument("--counts", type=Path, default=None, help="point counts table (Parquet)")
    s.add_argument("--associated", type=Path, default=None, help="associated points of the successes (Parquet)")
    s.add_argument("--summary", type=Path, default=None)
    s = sub.add_parser("report", help="before/after figures and statistics")
    s.add_argument("--round-tables", type=_round_arg, nargs="+", required=True,
                   help="ROUND=grasps.parquet[,...] per round (successes of that round's dataset)")
    s.add_argument("--object-dirs", type=Path, nargs="*", default=[])
    s.add_argument("--hand-dir", type=Path, required=True)
    s.add_argument("--out-dir", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log = setup_logging()
    if args.step == "conditions":
        from dexdata.debias.stage import run_debias

        result = run_debias(args.successes, args.object_dirs, args.hand_dir, args.num_proposals, args.seed,
                            args.round, args.grasp, args.debias, args.out, args.counts, args.associated,
                            args.summary, label_paths=args.labels)
    else:
        from dexdata.debias.conditions import read_grasp_tables
        from dexdata.debias.report import write_debias_report

        rounds = {r: read_grasp_tables(paths) for r, paths in args.round_tables}
        result = write_debias_report(rounds, args.object_dirs, args.hand_dir, args.out_dir)
    log.info("%s: %s", args.step, json.dumps(result, sort_keys=True, default=str)[:3000])
    return 0


if __name__ == "__main__":
    run_main(main)
