"""A first calibration of the mujoco backend's contact model against SAPIEN (issue #14, item 3).

    # after a default run (`snakemake --cores 2 simulate`), from the repository (one process)
    python benchmarks/mujoco_calibration.py --workdir data/work
    python benchmarks/mujoco_calibration.py --workdir data/work --settings before substeps16,solref0.00125 --json out.json

Reads the work folder's lift trajectories once (every hand and shard, the objects' CoACD parts at
each row's scale and pose, as the simulate stage does), labels them with SAPIEN once, then with
MuJoCo once per setting of a small grid of :class:`dexdata.physics.mujoco.MujocoParams` (each a
``MujocoBackend(mujoco=...)`` registered under its own name, run through
:func:`dexdata.physics.simulate_lift` as the stage runs it). The trajectories are split into two
halves by a hash of (hand, object_id, grasp_id): the setting with the best Cohen's kappa on half A
is the calibrated one, its agreement and kappa on half B the held-out result.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

from dexdata.machine import describe as machine
from dexdata.physics import LiftParams, SimObject, SimParams, simulate_lift
from dexdata.physics.mujoco import MujocoBackend, MujocoParams
from dexdata.physics.registry import register_backend

# every setting is BASE (MujocoParams' defaults before this calibration: 4 substeps, 0.02 s) with
# the fields of its GRID entry; "before" first (the reference setting, kept on ties). The first
# run chose substeps16,solref0.00125, now MujocoParams' defaults (docs/simulate.md).
BASE: dict = {"substeps": 4, "solref": (0.02, 2.0)}
GRID: dict[str, dict] = {
    "before": {},
    "solref0.01": {"solref": (0.01, 2.0)},
    "solref0.005": {"solref": (0.005, 2.0)},
    "solref0.02,d1": {"solref": (0.02, 1.0)},
    "solref0.01,d1": {"solref": (0.01, 1.0)},
    "solimp.95/.99": {"solimp": (0.95, 0.99, 0.001, 0.5, 2.0)},
    "condim6": {"condim": 6, "rolling_friction": 0.001},
    "torsion0.03": {"torsional_friction_m": 0.03},
    "impratio10": {"impratio": 10.0},
    "impratio10,solref0.01": {"impratio": 10.0, "solref": (0.01, 2.0)},
    "solref0.005,solimp.95/.99": {"solref": (0.005, 2.0), "solimp": (0.95, 0.99, 0.001, 0.5, 2.0)},
    "impratio10,torsion0.03": {"impratio": 10.0, "torsional_friction_m": 0.03},
    # second pass (after the first twelve: no setting of those moved Inspire off 0 successes)
    "noslip10": {"noslip_iterations": 10},
    "noslip10,solref0.01": {"noslip_iterations": 10, "solref": (0.01, 2.0)},
    "impratio10,noslip10": {"impratio": 10.0, "noslip_iterations": 10},
    # third pass: stiffer than the time-constant form allows. MuJoCo clamps a time constant to
    # 2 time steps (5 ms at 400 Hz: solref0.005 is that floor, stiffness ~1.1e4 /s^2); the direct
    # form (solref < 0: -stiffness [1/s^2], -damping [1/s], per unit effective mass) is not clamped.
    # Damping ratio 2 as the default: damping = 4 sqrt(stiffness). In the first passes the fingers
    # pressed the 0.1 kg object ~7 mm into the table at the start of the lift and lost it.
    "solref-4e4/-800": {"solref": (-40000.0, -800.0)},
    "solref-1e5/-1265": {"solref": (-100000.0, -1265.0)},
    "solref-1e5/-1265,noslip10": {"solref": (-100000.0, -1265.0), "noslip_iterations": 10},
    # fourth pass (the direct form above 2 time steps' stiffness diverged: unstable): more substeps,
    # so that a shorter time constant is allowed (800 Hz: 2.5 ms)
    "substeps8": {"substeps": 8},
    "substeps8,solref0.005": {"substeps": 8, "solref": (0.005, 2.0)},
    "substeps8,solref0.0025": {"substeps": 8, "solref": (0.0025, 2.0)},
    "substeps16,solref0.00125": {"substeps": 16, "solref": (0.00125, 2.0)},
    "substeps32,solref0.000625": {"substeps": 32, "solref": (0.000625, 2.0)},  # after the choice: the trend
    # diagnostics, MuJoCo only (RolloutParams overrides; SAPIEN keeps the config's): a stiffer
    # finger drive and a higher friction coefficient, to see whether MuJoCo's grip lacks force or grip
    "finger_kp x2": {"rollout": {"finger_stiffness": 10.0}},
    "friction1.5": {"rollout": {"friction": 1.5}},
}


def half(hand: str, object_id: str, grasp_id) -> str:
    """'A' or 'B': a deterministic hash of the trajectory's (hand, object_id, grasp_id)."""
    return "AB"[hashlib.sha1(f"{hand}/{object_id}/{grasp_id}".encode()).digest()[0] % 2]


def load(work: Path, hands: list[str], cfg: dict):
    """Per hand: (hand model dir, trajectories, objects, keys, rollout params), every shard's rows."""
    from dexdata.sim import stage

    out = {}
    objects_dirs = sorted((work / "assets" / "objects").iterdir())
    for hand in hands:
        hand_dir = work / "assets" / "hands" / hand
        trajs, objs, keys, rollout = [], [], [], None
        for shard in sorted((work / "trajectories" / hand).glob("*.parquet")):
            _, rows, dirs, r = stage._task_rows(shard, hand, objects_dirs, "lift", cfg["simulate"])
            if not rows:
                continue
            if rollout is not None and r != rollout:
                sys.exit(f"{shard}: other rollout parameters than the hand's earlier shards")
            rollout = r
            trajs += stage._trajectories(rows)
            objs += [SimObject.from_coacd_dir(dirs[x["object_id"]] / "coacd", x["scale_m"], x["object_pos_world_m"],
                                              x["object_quat_wxyz_world"]) for x in rows]
            keys += [(hand, x["object_id"], x["grasp_id"]) for x in rows]
        if trajs:
            out[hand] = (hand_dir / "model", trajs, objs, keys, rollout)
    return out


def label(data: dict, cfg: dict, backend: str, rollout_over: dict | None = None) -> tuple[dict, float]:
    """{(hand, object_id, grasp_id, row index): (success, failure_reason)} and the wall seconds
    (``rollout_over``: RolloutParams fields replaced for this backend only)."""
    lift = LiftParams.from_config(cfg["simulate"].get("lift", {}))
    sim = SimParams.from_config(cfg["objects"]["sim"])
    out, t0 = {}, time.perf_counter()
    for hand, (model_dir, trajs, objs, keys, rollout) in data.items():
        if rollout_over:
            rollout = dataclasses.replace(rollout, **rollout_over)
        results = simulate_lift(model_dir, trajs, objs, lift, rollout, sim, backend=backend)
        for i, (k, r) in enumerate(zip(keys, results)):
            out[(*k, i)] = (bool(r.success), r.failure_reason)
    return out, time.perf_counter() - t0


def agreement(pairs: list[tuple[bool, bool]]) -> tuple[float, float]:
    """(agreement, Cohen's kappa) of (reference, other) success pairs."""
    n = len(pairs)
    if not n:
        return float("nan"), float("nan")
    agree = sum(a == b for a, b in pairs) / n
    p_ref, p_other = sum(a for a, _ in pairs) / n, sum(b for _, b in pairs) / n
    chance = p_ref * p_other + (1 - p_ref) * (1 - p_other)
    return agree, (agree - chance) / (1 - chance) if chance < 1 else float("nan")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--workdir", default="data/work")
    p.add_argument("--hands", nargs="+", default=["shadow", "inspire", "ability"])
    p.add_argument("--config", nargs="*", default=[])
    p.add_argument("--settings", nargs="+", default=list(GRID), choices=list(GRID),
                   help="GRID names (default: all, about 15-35 s each on 2 loaded cores)")
    p.add_argument("--json", type=Path, help="write every setting's labels and numbers here")
    args = p.parse_args()
    from dexdata.config import load_config

    cfg = load_config(*args.config)
    data = load(Path(args.workdir), args.hands, cfg)
    if not data:
        sys.exit(f"no lift trajectories under {args.workdir}")
    print(f"machine: {machine('cpu')}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    ref, ref_s = label(data, cfg, "sapien")
    halves = {k: half(*k[:3]) for k in ref}
    n_a = sum(h == "A" for h in halves.values())
    hands = list(data)
    print(f"{len(ref)} lift trajectories ({', '.join(f'{h} {len(data[h][1])}' for h in hands)}); half A {n_a}, "
          f"half B {len(ref) - n_a}; SAPIEN {len(ref) / ref_s:.1f} rollouts/s; SAPIEN success "
          + ", ".join(f"{h} {sum(v[0] for k, v in ref.items() if k[0] == h)}/{len(data[h][1])}" for h in hands))
    rows = []
    for name in args.settings:
        fields = dict(GRID[name])
        rollout_over = fields.pop("rollout", None)
        mp = MujocoParams(**{**BASE, **fields})
        backend = f"mujoco-calib-{name}"
        register_backend(backend)(type(f"MujocoCalib{len(rows)}", (MujocoBackend,),
                                       {"__init__": lambda self, mp=mp: MujocoBackend.__init__(self, mp)}))
        got, secs = label(data, cfg, backend, rollout_over)
        text = ", ".join([*(f"{k}={v}" for k, v in fields.items()),
                          *(f"RolloutParams.{k}={v}" for k, v in (rollout_over or {}).items())]) or "before"
        if mp == MujocoParams() and not rollout_over:
            text += " (today's defaults)"
        row = {"setting": name, "params": text, "seconds": secs}
        for part in ("A", "B", "all"):
            pairs = [(ref[k][0], got[k][0]) for k in ref if part == "all" or halves[k] == part]
            row[part] = agreement(pairs)
        for h in hands:
            row[h] = sum(v[0] for k, v in got.items() if k[0] == h)
        row["reasons"] = dict(Counter(v[1] for v in got.values()))
        row["labels"] = {"/".join(map(str, k)): v for k, v in got.items()}
        rows.append(row)
        print(f"{name}: A {row['A'][0]:.3f}/{row['A'][1]:.2f} B {row['B'][0]:.3f}/{row['B'][1]:.2f} "
              f"all {row['all'][0]:.3f}/{row['all'][1]:.2f} {[row[h] for h in hands]} {row['reasons']} {secs:.0f} s",
              flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    score = {id(r): (round(r["A"][1], 6), round(r["A"][0], 6)) for r in rows}  # kappa, then agreement on A
    best = max(rows, key=lambda r: score[id(r)])  # the first in grid order ("before" first) wins a tie
    tied = [r for r in rows if score[id(r)] == score[id(best)]]
    print(f"\n| setting | MujocoParams (fields other than before's) | A agreement | A kappa | B agreement | B kappa | all agreement | all kappa | "
          f"MuJoCo success ({' / '.join(hands)}) | failure reasons | s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    for r in rows:
        mark = " (best on A)" if r is best else " (tied on A)" if r in tied else ""
        print(f"| {r['setting']}{mark} | {r['params']} | {100 * r['A'][0]:.1f}% | {r['A'][1]:.2f} | "
              f"{100 * r['B'][0]:.1f}% | {r['B'][1]:.2f} | {100 * r['all'][0]:.1f}% | {r['all'][1]:.2f} | "
              f"{' / '.join(str(r[h]) for h in hands)} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(r['reasons'].items()))} | {r['seconds']:.0f} |")
    sap = " / ".join(str(sum(v[0] for k, v in ref.items() if k[0] == h)) for h in hands)
    print(f"| SAPIEN (reference) | | | | | | | | {sap} | "
          f"{', '.join(f'{k} {v}' for k, v in sorted(Counter(v[1] for v in ref.values()).items()))} | {ref_s:.0f} |")
    base = next((r for r in rows if r["setting"] == "before"), None)
    print(f"\ncalibrated on half A ({n_a} trajectories): {best['setting']} ({best['params']}); held out on half B "
          f"({len(ref) - n_a}): agreement {100 * best['B'][0]:.1f}%, kappa {best['B'][1]:.2f}"
          + (f" (before: {100 * base['B'][0]:.1f}%, {base['B'][1]:.2f})" if base else ""))
    for r in tied[1:]:
        print(f"tied with it on half A: {r['setting']}: half B {100 * r['B'][0]:.1f}%, kappa {r['B'][1]:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine("cpu"), "reference": {"/".join(map(str, k)): v
                                         for k, v in ref.items()}, "halves": {"/".join(map(str, k)): v
                                         for k, v in halves.items()}, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
