"""The label-agreement study (issue #14 item 3): SAPIEN vs MuJoCo C (and MuJoCo Warp) on a study folder.

    # the study folder: python benchmarks/agreement_pool.py --workdir data/work --out data/agreement-study
    # MuJoCo C: a grid on 152 calibration items, then the held-out half with the chosen setting (one process)
    python benchmarks/agreement.py data/agreement-study --backends mujoco --calibrate 180 \
        --grid defaults substeps32,solref0.000625 --json data/agreement-study/results/mujoco-c.json
    # a GPU box (no SAPIEN, no work folder): MuJoCo Warp with the chosen setting, against SAPIEN's
    # stored labels and the stored MuJoCo C ones
    python benchmarks/agreement.py data/agreement-study --backends mjwarp --setting substeps32,solref0.000625,impratio10 \
        --stored mujoco=data/agreement-study/results/mujoco-c-impratio10.json --json out.json
    # one run per hand (in parallel), merged into one report
    python benchmarks/agreement.py data/agreement-study --from-json shadow.json inspire.json ability.json
    # the report of a stored run again (no simulation)
    python benchmarks/agreement.py data/agreement-study --from-json data/agreement-study/results/mujoco-c.json

Reads the study folder (:mod:`agreement_pool`: items, SAPIEN's stored labels, hand models,
objects), splits it per (hand, family) stratum into a calibration half and a held-out half
(:func:`agreement_pool.split_halves`, seeded), optionally labels the first ``--calibrate``
calibration items (a seeded, stratified subset) with MuJoCo C once per setting of :data:`GRID`
(:class:`dexdata.physics.mujoco.MujocoParams` fields over today's defaults) and picks the setting
with the best Cohen's kappa against SAPIEN there (then agreement; the first in grid order, the
defaults, on a tie). Then every ``--backends`` engine labels the held-out half with the chosen
setting (``--with-defaults``: MuJoCo C also with the defaults, when the choice differs), each
through ``get_backend(name).lift_rollouts`` (for the mujoco family of backends the instance is
made with ``mujoco=MujocoParams(...)``), and the report is printed (markdown) and written as
JSON: per hand and overall agreement, kappa, confusion (both / SAPIEN only / engine only /
neither), success rates, the Pearson correlation of the final centre-of-mass displacement and of
its z rise, the failure reasons behind the disagreements, per-family agreement, rollouts/s and
the machine; with two MuJoCo engines, their agreement with each other too.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from agreement_pool import label_items, read_study, select_balanced, sim_inputs, split_halves, study_params  # noqa: E402
from mujoco_calibration import agreement  # noqa: E402  (agreement, Cohen's kappa of (ref, other) pairs)

# MujocoParams fields of each setting, over the first calibration's setting (16 substeps, solref
# (0.00125, 2), impratio 1): MujocoParams' defaults until 2026-12-18, named "defaults" by the study's grid
# and its stored results; today's defaults are "substeps32,solref0.000625,impratio10" (docs/decisions.md).
# "defaults" first.
FIRST_CALIBRATION = {"substeps": 16, "solref": (0.00125, 2.0), "impratio": 1.0}
GRID: dict[str, dict] = {name: {**FIRST_CALIBRATION, **fields} for name, fields in {
    "defaults": {},
    "substeps32,solref0.000625": {"substeps": 32, "solref": (0.000625, 2.0)},
    "impratio10": {"impratio": 10.0},
    "noslip10": {"noslip_iterations": 10},
    "solref0.0025": {"solref": (0.0025, 2.0)},
    "solimp.95/.99": {"solimp": (0.95, 0.99, 0.001, 0.5, 2.0)},
    "condim6": {"condim": 6, "rolling_friction": 0.001},
    "substeps32,solref0.000625,pyramidal": {"substeps": 32, "solref": (0.000625, 2.0), "cone": "pyramidal"},
    "substeps64,solref0.0003125": {"substeps": 64, "solref": (0.0003125, 2.0)},
    "substeps32,solref0.000625,impratio10": {"substeps": 32, "solref": (0.000625, 2.0), "impratio": 10.0},
    "substeps32,solref0.000625,noslip10": {"substeps": 32, "solref": (0.000625, 2.0), "noslip_iterations": 10},
    "substeps32,solref0.000625,solimp.95/.99": {"substeps": 32, "solref": (0.000625, 2.0),
                                                "solimp": (0.95, 0.99, 0.001, 0.5, 2.0)},
}.items()}
MUJOCO_FAMILY = ("mujoco", "mjwarp")  # backends that take MujocoParams as mujoco=...


def confusion(pairs: list[tuple[bool, bool]]) -> tuple[int, int, int, int]:
    """(both succeed, reference only, other only, neither) of (reference, other) success pairs."""
    yy = sum(bool(a) and bool(b) for a, b in pairs)
    yn = sum(bool(a) and not b for a, b in pairs)
    ny = sum(bool(b) and not a for a, b in pairs)
    return yy, yn, ny, len(pairs) - yy - yn - ny


def pearson(x, y) -> float:
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or x.std() == 0 or y.std() == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def compare(ref: list[dict], other: list[dict]) -> dict:
    """Agreement numbers of two label lists (the same items, in order)."""
    pairs = [(a["success"], b["success"]) for a, b in zip(ref, other)]
    agree, kappa = agreement(pairs)
    yy, yn, ny, nn = confusion(pairs)
    n = len(pairs)
    return {"n": n, "agreement": agree, "kappa": kappa, "both": yy, "ref_only": yn, "other_only": ny, "neither": nn,
            "ref_success": (yy + yn) / n if n else float("nan"), "other_success": (yy + ny) / n if n else float("nan"),
            "r_displacement": pearson([a["com_displacement_m"] for a in ref], [b["com_displacement_m"] for b in other]),
            "r_rise": pearson([a["rise_m"] for a in ref], [b["rise_m"] for b in other]),
            "disagreements": dict(Counter(f"{a['reason']} / {b['reason']}" for a, b in zip(ref, other)
                                          if a["success"] != b["success"]).most_common())}


def failure_modes(ref: list[dict], other: list[dict], lift_height_m: float = 0.4) -> dict:
    """Where the disagreements come from: for the items one engine lifts and the other does not,
    the other's failure by its rise of the centre of mass: never touched, never lifted (< 2 cm),
    lost during the lift or hold (2 cm to ``lift_height_m`` - 5 cm), or lifted but judged otherwise
    (few fingers). Keys: "<engine that succeeded> ok: <how the other failed>"."""
    out: Counter = Counter()
    for a, b in zip(ref, other):
        if a["success"] == b["success"]:
            continue
        who, fail = ("ref", b) if a["success"] else ("other", a)
        if fail["reason"] == "never_touched":
            how = "never touched"
        elif fail["rise_m"] < 0.02:
            how = "never lifted (rise < 2 cm)"
        elif fail["rise_m"] < lift_height_m - 0.05:
            how = "lost during the lift or hold"
        else:
            how = f"lifted, {fail['reason']}"
        out[f"{who} ok: {how}"] += 1
    return dict(sorted(out.items()))


def rise_gap(ref: list[dict], other: list[dict]) -> dict:
    """Of the items both engines lift: the median and 90th percentile of |rise difference| [m]."""
    d = [abs(a["rise_m"] - b["rise_m"]) for a, b in zip(ref, other) if a["success"] and b["success"]]
    return {"n": len(d), "median_m": float(np.median(d)) if d else float("nan"),
            "p90_m": float(np.percentile(d, 90)) if d else float("nan")}


def print_report(report: dict, sub: list[dict], ref: list[dict], runs: dict, chosen: str) -> None:
    """The held-out tables (markdown) of ``runs`` against SAPIEN's ``ref`` and each other; the
    numbers go into ``report["held"]``."""
    for r in sub:  # derived strata of the perturbation
        r["perturbation"] = "original" if r["variant"] == 0 else r.get("mode", "wide")
        s = r["squeeze_scale"]
        r["squeeze"] = "0-0.5" if s < 0.5 else "0.5-1" if s < 1.0 else "1 (original)" if s == 1.0 else "1-1.5" \
            if s < 1.5 else "1.5-2"
    for name, got in runs.items():
        short = name.split(" ")[0]
        text, res = table_rows(f"**SAPIEN vs {name}** (held-out half, setting {chosen if '(' not in name else name})",
                               "SAPIEN", short, sub, ref, got)
        print(text)
        held = {"per_hand": res}
        for key in ("family", "perturbation", "squeeze"):
            t, held[f"per_{key}"] = table_rows(f"SAPIEN vs {name}, per {key} (held-out half)", "SAPIEN", short, sub,
                                               ref, got, key=key)
            print(t)
        hands = sorted({r["hand"] for r in sub})
        held["failure_modes"] = {h: failure_modes([ref[i] for i, r in enumerate(sub) if h in ("all", r["hand"])],
                                                  [got[i] for i, r in enumerate(sub) if h in ("all", r["hand"])])
                                 for h in [*hands, "all"]}
        held["rise_gap_both_ok"] = {h: rise_gap([ref[i] for i, r in enumerate(sub) if h in ("all", r["hand"])],
                                                [got[i] for i, r in enumerate(sub) if h in ("all", r["hand"])])
                                    for h in [*hands, "all"]}
        modes = sorted({k for v in held["failure_modes"].values() for k in v})
        print(f"\nSAPIEN vs {name}: the disagreements by how the failing engine failed (SAPIEN ok: {short} failed; "
              f"{short} ok: SAPIEN failed), and of the items both lift the |rise difference| (median, 90th "
              f"percentile)\n")
        print("| hand | " + " | ".join(m.replace("ref ok", "SAPIEN ok").replace("other ok", f"{short} ok")
                                      for m in modes) + " | both lift | median | p90 |")
        print("|---|" + "---:|" * (len(modes) + 3))
        for h in [*hands, "all"]:
            g = held["rise_gap_both_ok"][h]
            print(f"| {h} | " + " | ".join(str(held["failure_modes"][h].get(m, 0)) for m in modes)
                  + f" | {g['n']} | {num(1000 * g['median_m'], 0)} mm | {num(1000 * g['p90_m'], 0)} mm |")
        report["held"][f"sapien vs {name}"] = held
    engines = [n for n in runs if "(" not in n]
    for a_i, a in enumerate(engines):
        for b in engines[a_i + 1:]:
            text, res = table_rows(f"**{a} vs {b}** (held-out half)", a, b, sub, runs[a], runs[b])
            print(text)
            report["held"][f"{a} vs {b}"] = {"per_hand": res, "failure_modes": failure_modes(runs[a], runs[b]),
                                             "rise_gap_both_ok": rise_gap(runs[a], runs[b])}
    print("\n| engine | rollouts | seconds | rollouts/s |\n|---|---:|---:|---:|")
    for name, r in report["rates"].items():
        print(f"| {name} | {r['rollouts']} | {r['seconds']:.0f} | {r['rollouts_per_s']:.2f} |")


def sapien_labels(rows: list[dict]) -> list[dict]:
    return [{"success": bool(r["sapien_success"]), "reason": r["sapien_reason"], "rise_m": r["sapien_rise_m"],
             "com_displacement_m": r["sapien_com_displacement_m"], "com_shift_m": r["sapien_com_shift_m"]}
            for r in rows]


def make_backend(name: str, fields: dict):
    """A backend instance: ``get_backend(name)``; for the mujoco family one made with
    ``mujoco=MujocoParams(**fields)`` (today's defaults when ``fields`` is empty)."""
    from dexdata.physics.registry import get_backend

    try:
        engine = get_backend(name)
    except ValueError:
        if name != "mjwarp":
            raise
        import importlib

        importlib.import_module("dexdata.physics.mjwarp")  # registers itself, if not yet in ENGINE_MODULES
        engine = get_backend(name)
    if name in MUJOCO_FAMILY or getattr(engine, "mujoco", None) is not None:
        from dexdata.physics.mujoco import MujocoParams

        mp = MujocoParams(**fields)
        try:
            engine = type(engine)(mujoco=mp)
        except TypeError:
            if fields:
                sys.exit(f"backend {name!r} takes no mujoco=MujocoParams(...); run it with --setting defaults")
    elif fields:
        sys.exit(f"backend {name!r} is not a MuJoCo backend: MujocoParams {fields} do not apply")
    return engine


def label(study: Path, meta: dict, rows: list[dict], engine) -> tuple[list[dict], float]:
    """Labels of ``rows`` (any hands, in order) by ``engine``, one batch per hand; wall seconds."""
    out: list = [None] * len(rows)
    secs = 0.0
    by_hand = defaultdict(list)
    for i, r in enumerate(rows):
        by_hand[r["hand"]].append(i)
    for hand, idx in by_hand.items():
        lift, rollout, sim = study_params(meta, hand)
        trajs, objs = sim_inputs([rows[i] for i in idx], study / "objects")
        got, s = label_items(engine, study / "hands" / hand / "model", trajs, objs, lift, rollout, sim)
        secs += s
        for i, g in zip(idx, got):
            out[i] = g
    return out, secs


def pct(x) -> str:
    return "n/a" if x != x else f"{100 * x:.1f}%"


def num(x, d=2) -> str:
    return "n/a" if x != x else f"{x:.{d}f}"


def table_rows(title: str, ref_name: str, other_name: str, rows: list[dict], ref: list[dict], other: list[dict],
               key: str = "hand") -> tuple[str, dict]:
    """A markdown table (per ``key`` value, then all) and its numbers."""
    groups = sorted({r[key] for r in rows})
    res = {}
    lines = [f"\n{title}\n",
             f"| {key} | items | agreement | Cohen's kappa | both ok | {ref_name} only | {other_name} only | neither | "
             f"{ref_name} success | {other_name} success | r displacement | r rise |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for g in [*groups, "all"]:
        idx = [i for i, r in enumerate(rows) if g == "all" or r[key] == g]
        c = compare([ref[i] for i in idx], [other[i] for i in idx])
        res[g] = c
        lines.append(f"| {'**all**' if g == 'all' else g} | {c['n']} | {pct(c['agreement'])} | {num(c['kappa'])} | "
                     f"{c['both']} | {c['ref_only']} | {c['other_only']} | {c['neither']} | {pct(c['ref_success'])} | "
                     f"{pct(c['other_success'])} | {num(c['r_displacement'])} | {num(c['r_rise'])} |")
    return "\n".join(lines), res


def merge_runs(paths: list[Path]) -> dict:
    """One report of several runs' --json on disjoint held-out items of one study split (e.g. one run
    per hand): their labels concatenated; the settings chosen must agree, the items must not overlap."""
    runs = [json.loads(Path(p).read_text()) for p in paths]
    first = runs[0]
    for path, run in zip(paths[1:], runs[1:]):
        for key in ("split_seed", "chosen"):
            if run.get(key) != first.get(key):
                sys.exit(f"{path}: {key} {run.get(key)!r} differs from {paths[0]}'s {first.get(key)!r}")
        if set(run["labels"]) != set(first["labels"]):
            sys.exit(f"{path}: labels of {sorted(run['labels'])}, {paths[0]} has {sorted(first['labels'])}")
    seen: set[int] = set()
    for path, run in zip(paths, runs):
        if seen & set(run["labels"]["held_items"]):
            sys.exit(f"{path}: held-out items overlap an earlier file's")
        seen |= set(run["labels"]["held_items"])
    merged = {**first, "labels": {k: [x for run in runs for x in run["labels"][k]] for k in first["labels"]},
              "held_items": sum(run["held_items"] for run in runs),
              "machine": "; ".join(dict.fromkeys(run["machine"] for run in runs)),
              "rates": {name: {"rollouts": sum(run["rates"][name]["rollouts"] for run in runs),
                               "seconds": sum(run["rates"][name]["seconds"] for run in runs)}
                        for name in first["rates"] if all(name in run["rates"] for run in runs)}}
    for rate in merged["rates"].values():
        rate["rollouts_per_s"] = rate["rollouts"] / rate["seconds"]
    merged["grid"] = [c for run in runs for c in run["grid"]]
    return merged


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", type=Path, help="a study folder of benchmarks/agreement_pool.py")
    p.add_argument("--backends", nargs="+", default=["mujoco"], help="engines to label with (registry names)")
    p.add_argument("--calibrate", type=int, default=0,
                   help="calibration items for the MuJoCo C grid (0: no grid, --setting is used)")
    p.add_argument("--grid", nargs="+", default=["defaults", "substeps32,solref0.000625"],
                   choices=list(GRID), help="GRID settings of the calibration (the first wins a tie)")
    p.add_argument("--setting", default="defaults", choices=list(GRID), help="the setting without --calibrate")
    p.add_argument("--with-defaults", action="store_true",
                   help="also label the held-out half with MuJoCo C's defaults when the chosen setting differs")
    p.add_argument("--held", type=int, default=0, help="held-out items to label (a stratified subset; 0: all)")
    p.add_argument("--hands", nargs="+", default=None,
                   help="only these hands' items (the halves are split over all items first, so an item "
                        "stays in its half)")
    p.add_argument("--split-seed", type=int, default=2014)
    p.add_argument("--json", type=Path)
    p.add_argument("--stored", nargs="*", default=[], metavar="NAME=JSON",
                   help="labels of an earlier run (its --json; NAME: the engine's name there, e.g. "
                        "mujoco=data/agreement-study/results/mujoco-c.json), compared as if run here; "
                        "the held-out items must be the same")
    p.add_argument("--from-json", type=Path, nargs="+",
                   help="no simulation: print the report of earlier runs' --json again (on their held-out items); "
                        "several: runs on disjoint items (e.g. one per --hands) merged into one report")
    p.add_argument("--load", type=Path, nargs="*", default=[],
                   help="Python files to run first (each may register a backend with register_backend)")
    args = p.parse_args()
    import runpy

    for path in args.load:
        runpy.run_path(str(path), run_name=f"dexdata_agreement_{path.stem}")
    from dexdata.machine import describe

    device = "cuda" if any(b != "mujoco" for b in args.backends) else "cpu"
    meta, rows = read_study(args.study)
    strata = [(r["hand"], r["family"]) for r in rows]
    halves = split_halves(strata, args.split_seed)
    hands = set(args.hands or {r["hand"] for r in rows})
    cal = [i for i, h in enumerate(halves) if h == "cal" and rows[i]["hand"] in hands]
    held = [i for i, h in enumerate(halves) if h == "held" and rows[i]["hand"] in hands]

    def subset(idx, n):
        """A stratified subset of n of idx (seeded; balanced by SAPIEN label within each stratum)."""
        if not n or n >= len(idx):
            return idx
        per = max(2, n // len({strata[i] for i in idx}))
        sel = select_balanced([rows[i]["sapien_success"] for i in idx], [strata[i] for i in idx], per,
                              args.split_seed + 1)
        return sorted(idx[j] for j in sel)

    sap = sapien_labels(rows)
    if args.from_json:
        old = merge_runs(args.from_json)
        held_sel = old["labels"]["held_items"]
        runs = {k: v for k, v in old["labels"].items() if k != "held_items"}
        old["held"] = {}
        print(f"{', '.join(map(str, args.from_json))}: {old['machine']}; chosen {old['chosen']}")
        print_report(old, [rows[i] for i in held_sel], [sap[i] for i in held_sel], runs, old["chosen"])
        if args.json:
            args.json.write_text(json.dumps(old, indent=1, default=float))
        return
    report = {"study": str(args.study), "study_meta": {k: meta[k] for k in ("items", "sapien_success", "seed",
                                                                               "candidates", "machine")},
              "machine": describe(device), "load_before": os.getloadavg(), "split_seed": args.split_seed,
              "calibration_items": len(cal), "held_items": len(held), "grid": [], "held": {}, "rates": {}}
    print(f"machine: {report['machine']}\nload average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"study {args.study}: {len(rows)} items (SAPIEN ok {sum(r['sapien_success'] for r in rows)}), "
          f"calibration half {len(cal)}, held-out half {len(held)}", flush=True)
    chosen = args.setting
    if args.calibrate:
        cal_sel = subset(cal, args.calibrate)
        sub = [rows[i] for i in cal_sel]
        ref = [sap[i] for i in cal_sel]
        print(f"calibration grid on {len(sub)} calibration items "
              f"({dict(Counter(r['hand'] for r in sub))}, SAPIEN ok {sum(x['success'] for x in ref)})", flush=True)
        for name in args.grid:
            got, secs = label(args.study, meta, sub, make_backend("mujoco", GRID[name]))
            c = compare(ref, got)
            c.update(setting=name, seconds=secs, rollouts_per_s=len(sub) / secs,
                     reasons=dict(Counter(g["reason"] for g in got)),
                     per_hand={h: compare([ref[j] for j, r in enumerate(sub) if r["hand"] == h],
                                          [got[j] for j, r in enumerate(sub) if r["hand"] == h])
                               for h in sorted({r["hand"] for r in sub})})
            report["grid"].append(c)
            print(f"  {name}: agreement {pct(c['agreement'])}, kappa {num(c['kappa'])}, MuJoCo ok "
                  f"{c['both'] + c['other_only']}, {c['reasons']}, {secs:.0f} s", flush=True)
        best = max(report["grid"], key=lambda c: (round(c["kappa"], 6), round(c["agreement"], 6)))
        chosen = best["setting"]
        print(f"\n| setting (MujocoParams over the defaults) | items | agreement | kappa | "
              + " | ".join(f"kappa {h}" for h in sorted({r['hand'] for r in sub}))
              + " | MuJoCo success | SAPIEN success | rollouts/s |")
        print("|---|---:|---:|---:|" + "---:|" * len({r['hand'] for r in sub}) + "---:|---:|---:|")
        for c in report["grid"]:
            mark = " (chosen)" if c["setting"] == chosen else ""
            print(f"| {c['setting']}{mark} | {c['n']} | {pct(c['agreement'])} | {num(c['kappa'])} | "
                  + " | ".join(num(v["kappa"]) for v in c["per_hand"].values())
                  + f" | {pct(c['other_success'])} | {pct(c['ref_success'])} | {c['rollouts_per_s']:.2f} |")
    report["chosen"] = chosen
    held_sel = subset(held, args.held)
    sub = [rows[i] for i in held_sel]
    ref = [sap[i] for i in held_sel]
    runs: dict[str, list[dict]] = {}
    settings = [(b, chosen) for b in args.backends]
    if args.with_defaults and chosen != "defaults" and "mujoco" in args.backends:
        settings.append(("mujoco", "defaults"))
    print(f"\nheld-out half: {len(sub)} items ({dict(Counter(r['hand'] for r in sub))}, SAPIEN ok "
          f"{sum(x['success'] for x in ref)}); setting {chosen}", flush=True)
    for backend, setting in settings:
        name = backend if setting == chosen else f"{backend} ({setting})"
        got, secs = label(args.study, meta, sub, make_backend(backend, GRID[setting] if backend in MUJOCO_FAMILY
                                                              else {}))
        runs[name] = got
        report["rates"][name] = {"rollouts": len(sub), "seconds": secs, "rollouts_per_s": len(sub) / secs}
        print(f"  {name}: {len(sub)} rollouts in {secs:.0f} s ({len(sub) / secs:.2f}/s), "
              f"{dict(Counter(g['reason'] for g in got))}", flush=True)
    for spec in args.stored:
        name, _, path = spec.partition("=")
        old = json.loads(Path(path).read_text())
        position = {item: j for j, item in enumerate(old["labels"]["held_items"])}
        if not set(held_sel) <= set(position):
            sys.exit(f"{path}: does not hold labels of this run's held-out items (same study, --split-seed, "
                     f"--held?)")
        if name not in old["labels"]:
            sys.exit(f"{path}: no labels of {name!r} (has {[k for k in old['labels'] if k != 'held_items']})")
        key = f"{name} (stored, {old.get('chosen', '?')})" if name in runs else name  # beside this run's own
        runs[key] = [old["labels"][name][position[item]] for item in held_sel]  # this run's items, in its order
        report["rates"][f"{key} (stored: {old['machine']})"] = old["rates"][name]
        print(f"  {key}: {len(runs[key])} labels stored in {path} ({old['machine']})")
    report["load_after"] = os.getloadavg()
    print_report(report, sub, ref, runs, chosen)
    print(f"SAPIEN (the study's pool, {meta['machine']}): {meta.get('sapien_rollouts_per_s') or float('nan'):.1f} "
          f"rollouts/s")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        report["labels"] = {"held_items": held_sel, **{n: [{k: g[k] for k in ("success", "reason", "rise_m",
                                                                             "com_displacement_m")} for g in got]
                                                       for n, got in runs.items()}}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1, default=float))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
