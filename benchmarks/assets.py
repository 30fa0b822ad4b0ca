"""Asset-stage benchmark: seconds per object for each step, per shape family.

    python benchmarks/assets.py [--count 13] [--config config/ci.yaml]

Runs the real step functions (repair, CoACD, point cloud, SAPIEN stable poses) on procedural
objects in a temporary folder, then fits the spheres and contacts of each configured hand, and
prints a table with the machine it ran on.
"""

from __future__ import annotations

from dexdata.machine import describe as machine

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np



def main() -> None:
    from dexdata.assets import stage as asset_stage
    from dexdata.assets.stable import check_object_poses
    from dexdata.objects import folders
    from dexdata.objects.procedural import FAMILIES
    from dexdata.objects.sources import enumerate_objects
    from dexdata.config import load_config
    from dexdata.hands import stage as hand_stage
    p = argparse.ArgumentParser()
    p.add_argument("--count", type=int, default=len(FAMILIES))
    p.add_argument("--config", type=Path, nargs="*", default=[])
    p.add_argument("--hands", nargs="*", default=None)
    args = p.parse_args()
    cfg = load_config(*args.config)
    obj = cfg["objects"]
    specs = enumerate_objects({"sources": [{"type": "procedural", "name": "b", "count": args.count}]},
                              cfg["seed"], ".")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec in specs:
            d = Path(tmp) / spec.object_id
            t = {}
            t0 = time.perf_counter()
            asset_stage.prepare_object(spec, obj["repair"], d / "prepared")
            t["prepare"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            asset_stage.decompose_object(d / "prepared", obj["coacd"], cfg["seed"], d / "coacd")
            t["coacd"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            asset_stage.sample_object_points(d / "prepared", obj["point_cloud"], cfg["seed"], d / "points")
            t["points"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            st = check_object_poses(d / "prepared", d / "coacd", obj["scales"], obj["stable_poses"],
                                    obj["sim"], d / "stable")
            t["stable"] = time.perf_counter() - t0
            parts = folders.read_status(d / "coacd", "coacd").get("num_parts", 0)
            n_stable = sum(v["stable"] for v in st.get("per_scale", {}).values())
            rows.append((spec.family, t, parts, n_stable))
        print(f"machine: {machine()}")
        print(f"config: {' + '.join(map(str, args.config)) or 'default'}; scales {obj['scales']}\n")
        print(f"{'family':<14} {'prepare s':>9} {'coacd s':>8} {'points s':>8} {'stable s':>8} {'parts':>5} {'stable poses':>12}")
        for fam, t, parts, n in rows:
            print(f"{fam:<14} {t['prepare']:>9.2f} {t['coacd']:>8.2f} {t['points']:>8.2f} {t['stable']:>8.2f} {parts:>5} {n:>12}")
        tot = {k: np.mean([r[1][k] for r in rows]) for k in rows[0][1]}
        print(f"{'mean':<14} {tot['prepare']:>9.2f} {tot['coacd']:>8.2f} {tot['points']:>8.2f} {tot['stable']:>8.2f}")

        hands = cfg["hands"]["build"] if args.hands is None else args.hands
        if hands:
            print(f"\n{'hand':<10} {'model s':>8} {'spheres s':>9} {'contacts s':>10} {'spheres':>7} {'min cov':>7} {'max over mm':>11}")
        for hand in hands:
            entry = cfg["hands"]["registry"][hand]
            hd = Path(tmp) / "hands" / hand
            t0 = time.perf_counter()
            hand_stage.build_hand_model(hand, entry, str(Path(__file__).resolve().parents[1]), hd / "model")
            tm = time.perf_counter() - t0
            sph = dict(cfg["hands"]["spheres"])
            sph["per_link"] = entry.get("spheres_per_link", sph["per_link"])
            t0 = time.perf_counter()
            s = hand_stage.build_hand_spheres(hd / "model", sph, cfg["seed"], hd / "spheres")
            ts = time.perf_counter() - t0
            t0 = time.perf_counter()
            hand_stage.build_hand_contacts(hd / "model", cfg["hands"]["contacts"], cfg["seed"], hd / "contacts")
            tc = time.perf_counter() - t0
            print(f"{hand:<10} {tm:>8.2f} {ts:>9.2f} {tc:>10.2f} {s['num_spheres']:>7} {s['min_coverage']:>7.3f}"
                  f" {1000 * s['max_overshoot_m']:>11.2f}")


if __name__ == "__main__":
    main()
