"""Articulation label agreement (issue #14): MuJoCo C at several ``impratio`` values against SAPIEN.

    # the built default run (read-only): its trajectories, SAPIEN's labels, its resolved config
    nice python benchmarks/articulation_agreement.py --workdir /tmp/default-run/data/work \
        --impratio 1 10 --json /tmp/articulation-agreement.json

Reads every articulation trajectory table of a built work folder that SAPIEN labelled: the default
run's ``articulation/trajectories/<hand>.parquet`` with ``articulation/simulate/<hand>.parquet``,
and each generated round's proposals ``generate/articulation/<hand>/round-<r>/r<r>-trajectories.parquet``
with ``r<r>-simulate.parquet`` (the merged ``trajectories.parquet`` of a round repeats earlier rows,
so it is not read). Each table is labelled again by the ``mujoco`` backend once per ``--impratio``
value, through the simulate stage's own entry
(:func:`dexdata.sim.stage.simulate_articulation_trajectories`, ``backend="mujoco"`` and
``engine_options`` from :func:`dexdata.physics.engine_options`: the run's ``simulate.mujoco`` with
``impratio`` replaced), with the run's resolved config (``release/<name>/<version>-config.json``:
``simulate.rollout``, ``objects.sim``), into a temporary folder. SAPIEN's stored rows must have the
same keys in the same order (else an error naming both files).

Prints (markdown) the machine, then per hand and overall: items, for each impratio the agreement and
Cohen's kappa with SAPIEN, the confusion (both succeed / SAPIEN only / MuJoCo only / neither), success
rates, the (SAPIEN reason / MuJoCo reason) pairs of the disagreements; per object family the same;
the items whose MuJoCo label changes between the impratio values; the median |opening difference|
of the items both engines open; wall seconds per impratio. ``--json`` writes every row's labels too.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from dexdata.config import read_resolved_config
from dexdata.machine import describe as machine
from dexdata.physics import engine_options
from dexdata.sim.stage import KEY_COLUMNS, simulate_articulation_trajectories

sys.path.insert(0, str(Path(__file__).resolve().parent))
from agreement import confusion  # noqa: E402  (both, reference only, other only, neither)
from mujoco_calibration import agreement  # noqa: E402  (agreement, Cohen's kappa of (ref, other) pairs)

LABEL_COLUMNS = ("success", "failure_reason", "opening", "num_contact_fingers", "contact_fingers")


def resolved_config(workdir: Path) -> tuple[Path, dict]:
    """The one resolved config of the work folder's release (``release/<name>/<version>-config.json``)."""
    found = sorted(workdir.glob("release/*/*-config.json"))
    if len(found) != 1:
        raise SystemExit(f"{workdir}/release: expected one resolved config <name>/<version>-config.json, "
                         f"found {[str(p) for p in found] or 'none'}")
    return found[0], read_resolved_config(found[0])


def labelled_tables(workdir: Path, hands: list[str]) -> list[dict]:
    """(source, hand, trajectories path, SAPIEN labels path) of every SAPIEN-labelled articulation table."""
    out = []
    for hand in hands:
        pairs = [("default", workdir / "articulation" / "trajectories" / f"{hand}.parquet",
                  workdir / "articulation" / "simulate" / f"{hand}.parquet")]
        for rdir in sorted((workdir / "generate" / "articulation" / hand).glob("round-*")):
            r = int(rdir.name.split("-")[1])
            if r > 0:
                pairs.append((f"round-{r}", rdir / f"r{r}-trajectories.parquet", rdir / f"r{r}-simulate.parquet"))
        for source, traj, sapien in pairs:
            for p in (traj, sapien):
                if not p.exists():
                    raise SystemExit(f"{p}: missing (a built work folder has the trajectories and SAPIEN's labels)")
            out.append({"source": source, "hand": hand, "trajectories": traj, "sapien": sapien})
    return out


def read_labels(path: Path, keys: list[tuple] | None = None, other: Path | None = None) -> tuple[list[tuple], list[dict]]:
    """Key tuples and label dicts of a simulate_articulation table; with ``keys``, checked to be those."""
    t = pq.read_table(path, columns=[*KEY_COLUMNS, *LABEL_COLUMNS])
    rows = t.to_pylist()
    got = [tuple(r[c] for c in KEY_COLUMNS) for r in rows]
    if keys is not None and got != keys:
        raise SystemExit(f"{path}: its rows' keys {KEY_COLUMNS} differ from those of {other} "
                         f"({len(got)} vs {len(keys)} rows)")
    return got, [{c: r[c] for c in LABEL_COLUMNS} for r in rows]


def mujoco_labels(table: dict, workdir: Path, cfg: dict, impratio: float, tmp: Path) -> tuple[list[dict], float]:
    """The MuJoCo C labels of one table at ``impratio`` (the simulate stage's entry); wall seconds."""
    hand = table["hand"]
    objects = sorted({r for r in pq.read_table(table["trajectories"], columns=["object_id"])
                     .column("object_id").to_pylist()})
    out = tmp / f"{hand}-{table['source']}-impratio{impratio:g}.parquet"
    options = engine_options(["mujoco"], {**cfg["simulate"]["mujoco"], "impratio": float(impratio)})
    t0 = time.perf_counter()
    simulate_articulation_trajectories(workdir / "assets" / "hands" / hand, table["trajectories"],
                                       [workdir / "assets" / "articulated" / o for o in objects],
                                       {"rollout": cfg["simulate"]["rollout"]}, out, None, cfg["objects"]["sim"],
                                       backend="mujoco", engine_options=options)
    secs = time.perf_counter() - t0
    keys, _ = read_labels(table["sapien"])
    return read_labels(out, keys, table["sapien"])[1], secs


def family(object_id: str) -> str:
    """``art-lid_box-0001`` -> ``lid_box``."""
    m = re.fullmatch(r"art-(.+)-\d+", object_id)
    return m.group(1) if m else object_id


def pct(x: float) -> str:
    return "n/a" if x != x else f"{100 * x:.1f}%"


def num(x: float, d: int = 2) -> str:
    return "n/a" if x != x else f"{x:.{d}f}"


def compare(ref: list[dict], other: list[dict]) -> dict:
    pairs = [(bool(a["success"]), bool(b["success"])) for a, b in zip(ref, other)]
    agree, kappa = agreement(pairs)
    both, ref_only, other_only, neither = confusion(pairs)
    n = len(pairs)
    gap = [abs(a["opening"] - b["opening"]) for a, b in zip(ref, other) if a["success"] and b["success"]]
    return {"n": n, "agreement": agree, "kappa": kappa, "both": both, "sapien_only": ref_only,
            "mujoco_only": other_only, "neither": neither,
            "sapien_success": (both + ref_only) / n if n else float("nan"),
            "mujoco_success": (both + other_only) / n if n else float("nan"),
            "median_opening_gap": float(np.median(gap)) if gap else float("nan"),
            "disagreements": dict(Counter(f"{a['failure_reason']} / {b['failure_reason']}"
                                          for a, b in zip(ref, other) if a["success"] != b["success"]).most_common())}


def table(title: str, key: str, items: list[dict], impratios: list[float]) -> tuple[str, dict]:
    groups = sorted({it[key] for it in items})
    head = "| " + key + " | items | " + " | ".join(
        f"impratio {x:g}: agreement | kappa | both ok / SAPIEN only / MuJoCo only / neither | MuJoCo success | "
        f"median opening gap | disagreements (SAPIEN / MuJoCo)" for x in impratios) + " |"
    cols = 1 + 6 * len(impratios)
    lines = [f"\n{title}\n", head, "|---|---:|" + "---:|" * (cols - 1)]
    res = {}
    for g in [*groups, "all"]:
        sel = [it for it in items if g == "all" or it[key] == g]
        ref = [it["sapien"] for it in sel]
        res[g] = {f"{x:g}": compare(ref, [it["mujoco"][f"{x:g}"] for it in sel]) for x in impratios}
        cells = []
        for x in impratios:
            c = res[g][f"{x:g}"]
            dis = ", ".join(f"{k} {v}" for k, v in c["disagreements"].items()) or "-"
            cells.append(f"{pct(c['agreement'])} | {num(c['kappa'])} | {c['both']} / {c['sapien_only']} / "
                         f"{c['mujoco_only']} / {c['neither']} | {pct(c['mujoco_success'])} | "
                         f"{num(c['median_opening_gap'], 3)} | {dis}")
        sap = res[g][f"{impratios[0]:g}"]["sapien_success"]
        lines.append(f"| {'**all**' if g == 'all' else g} (SAPIEN {pct(sap)}) | {len(sel)} | " + " | ".join(cells) + " |")
    return "\n".join(lines), res


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--workdir", type=Path, default=Path("data/work"), help="a built work folder (read only)")
    p.add_argument("--hands", nargs="+", default=["shadow", "inspire", "ability"])
    p.add_argument("--impratio", nargs="+", type=float, default=[1.0, 10.0])
    p.add_argument("--json", type=Path, default=None, help="write the numbers and every row's labels here")
    args = p.parse_args()

    cfg_path, cfg = resolved_config(args.workdir)
    tables = labelled_tables(args.workdir, args.hands)
    items: list[dict] = []
    seconds = {f"{x:g}": 0.0 for x in args.impratio}
    with tempfile.TemporaryDirectory(prefix="arti-agree-") as tmp:
        for t in tables:
            keys, sapien = read_labels(t["sapien"])
            by_x = {}
            for x in args.impratio:
                by_x[f"{x:g}"], s = mujoco_labels(t, args.workdir, cfg, x, Path(tmp))
                seconds[f"{x:g}"] += s
            for i, k in enumerate(keys):
                items.append({"source": t["source"], "hand": t["hand"], "object_id": k[0], "family": family(k[0]),
                              "grasp_id": k[4], "sapien": sapien[i], "mujoco": {x: v[i] for x, v in by_x.items()}})
            print(f"{t['hand']} {t['source']}: {len(keys)} rollouts", file=sys.stderr, flush=True)

    print(f"# Articulation label agreement: SAPIEN vs MuJoCo C (impratio {', '.join(f'{x:g}' for x in args.impratio)})\n")
    print(f"machine: {machine()}\nwork folder: {args.workdir} (config {cfg_path}); "
          f"simulate.mujoco {json.dumps(cfg['simulate']['mujoco'], sort_keys=True)} with impratio replaced")
    report = {"machine": machine(), "workdir": str(args.workdir), "impratio": args.impratio, "seconds": seconds}
    for key, title in (("hand", "per hand (default run and generated rounds)"), ("family", "per object family"),
                       ("source", "per source table")):
        text, report[f"per_{key}"] = table(f"**SAPIEN vs MuJoCo C, {title}**", key, items, args.impratio)
        print(text)
    if len(args.impratio) > 1:
        a, b = f"{args.impratio[0]:g}", f"{args.impratio[-1]:g}"
        flips = [it for it in items if it["mujoco"][a]["success"] != it["mujoco"][b]["success"]]
        print(f"\n**MuJoCo labels that change from impratio {a} to {b}**: {len(flips)} of {len(items)}\n")
        if flips:
            print(f"| hand | source | object | grasp | SAPIEN | impratio {a} | impratio {b} |\n|---|---|---|---:|---|---|---|")
            for it in flips:
                cell = [f"{d['failure_reason']} ({d['opening']:.3f}, {d['num_contact_fingers']} fingers)"
                        for d in (it["sapien"], it["mujoco"][a], it["mujoco"][b])]
                print(f"| {it['hand']} | {it['source']} | {it['object_id']} | {it['grasp_id']} | " + " | ".join(cell) + " |")
    print("\n| impratio | rollouts | wall seconds | rollouts/s |\n|---:|---:|---:|---:|")
    for x, s in seconds.items():
        print(f"| {x} | {len(items)} | {s:.0f} | {len(items) / s:.2f} |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({**report, "items": items}, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
