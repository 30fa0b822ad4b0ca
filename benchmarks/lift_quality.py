"""Lift success of optimised grasps: seed grasps -> lift trajectories -> SAPIEN labels.

    # a quality run (optimised anywhere, e.g. on a GPU) of benchmarks/seed_opt.py, then on a machine
    # with the assets (data/work):
    python benchmarks/lift_quality.py --quality benchmarks/results/quality.pkl \\
        --inputs benchmarks/results/seed_inputs_shadow.pkl

Keeps the grasps by the run's `keep` thresholds, plans one lift trajectory per kept grasp
(`dexdata.motion.lift`, default trajectory parameters) and labels it with the simulator filter
(`dexdata.physics.simulate_lift`, default lift rule: the object rises >= 0.35 m with >= 2 fingers on it).
"""

from __future__ import annotations

import argparse
import pickle
import time
from collections import Counter
from pathlib import Path

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quality", required=True)
    p.add_argument("--inputs", required=True)
    p.add_argument("--workdir", default="data/work")
    p.add_argument("--kernel-cache", default=None)
    p.add_argument("--limit", type=int, default=0, help="at most this many grasps (0: all kept)")
    args = p.parse_args()
    import trimesh
    from scipy.spatial.transform import Rotation

    from dexdata.grasp.hand import HandGeometry
    from dexdata.grasp.batch import grasp_table
    from dexdata.objects.items import table_mesh
    from dexdata.kernels_setup import init_warp
    from dexdata.machine import describe
    from dexdata.motion.lift import KeyPoses, LiftTrajectoryParams, plan_lift
    from dexdata.physics import SimObject, simulate_lift

    init_warp(args.kernel_cache)
    sys_path = Path(__file__).resolve().parent
    import sys

    sys.path.insert(0, str(sys_path))
    from seed_opt import _items

    with open(args.inputs, "rb") as f:
        data = pickle.load(f)
    with open(args.quality, "rb") as f:
        q = pickle.load(f)
    meshes = [trimesh.Trimesh(o["vertices"], o["faces"], process=False) for o in data["objects"]]
    items = _items(data, meshes)
    cfg = q["cfg"]
    table = grasp_table(q["hand"], q["joint_names"], items, q["res"], cfg["keep"], "table", cfg["grasps_per_item"])
    rows = table.to_pylist()
    if args.limit:
        rows = rows[: args.limit]
    work = Path(args.workdir)
    hand = HandGeometry.load(work / "assets" / "hands" / q["hand"], "cpu")
    index = {(it.object_id, it.scale_m, it.pose_id): k for k, it in enumerate(items)}
    quat = np.array([r["root_quat_wxyz_world"] for r in rows])
    keys = KeyPoses(np.array([r["root_pos_world_m"] for r in rows]), Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_matrix(),
                    np.array([r["joint_pos_rad"] for r in rows], dtype=float))
    print(f"machine: {describe('cpu')}")
    print(f"{q['hand']}: {len(q['res']['energy'])} grasps optimised on {q['machine']}; {len(rows)} kept")
    t0 = time.perf_counter()
    plan = plan_lift(hand, keys, meshes, np.array([index[(r["object_id"], r["scale_m"], r["pose_id"])] for r in rows]),
                     table_mesh(), np.random.default_rng(0), LiftTrajectoryParams())
    t1 = time.perf_counter()
    objects = [SimObject.from_coacd_dir(work / "assets" / "objects" / r["object_id"] / "coacd", r["scale_m"],
                                        r["object_pos_world_m"], r["object_quat_wxyz_world"]) for r in rows]
    base = Rotation.from_quat(plan["base_quat_wxyz_world"][:, [1, 2, 3, 0]]).as_matrix()
    trajs = []
    for f, k, b in zip(plan["frames"], plan["key_frame"], base):
        pose = np.eye(4)
        pose[:3, :3] = b
        trajs.append({"frames": f, "key_frame": int(k), "base_pose_world": pose})
    results = simulate_lift(work / "assets" / "hands" / q["hand"] / "model", trajs, objects)
    t2 = time.perf_counter()
    reasons = Counter(r.failure_reason for r in results)
    ok = reasons.get("ok", 0)
    print(f"planned {len(rows)} trajectories in {t1 - t0:.1f} s, simulated in {t2 - t1:.1f} s")
    print(f"lift success {ok}/{len(results)} = {ok / max(1, len(results)):.1%}; reasons {dict(sorted(reasons.items()))}")
    per_obj = Counter((r["object_id"], res.success) for r, res in zip(rows, results))
    for obj in sorted({r["object_id"] for r in rows}):
        n_ok, n_all = per_obj[(obj, True)], per_obj[(obj, True)] + per_obj[(obj, False)]
        print(f"  {obj}: {n_ok}/{n_all}")


if __name__ == "__main__":
    main()
