"""Release-stage benchmark: publishing, verifying, loading and exporting a release of N demonstrations.

    python benchmarks/release.py --rows 1000 10000 100000 --hand-dof 24

Synthetic round datasets (the generate stage's schema, random values, 64 frames x (6 + DoF)
float32 per trajectory, one hand, two rounds) stand in for the engine's output, so the numbers
are the release code's own: ``build_release`` (Parquet parts, info/manifest, dataset card,
croissant.json, report.html), ``verify_release`` (sha256 of every file, schemas),
``load_release`` (one hand as pandas) and ``export_lerobot`` (one LeRobot v3.0 dataset); ``v2
build`` publishes a second version, 10% larger, whose report compares it with the first
(entropy and nearest-neighbour diversity, the latter on at most 20,000 poses per side).
Sizes are of the release folder. Peak RSS is the process's (ru_maxrss) after each size.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.machine import describe as machine

NUM_FRAMES = 64


def round_dataset(path: Path, hand: str, dof: int, rows: int, num_objects: int, seed: int = 0) -> None:
    from dexdata.generate import schema as gen_schema

    rng = np.random.default_rng(seed)
    joints = [f"j{i}" for i in range(dof)]
    frames = ["x", "y", "z", "a", "b", "c", *joints]
    schema = gen_schema.dataset_schema(hand, joints, frames, NUM_FRAMES)
    objects = [f"proc-box-{i:04d}" for i in range(num_objects)]
    half = rows // 2

    def fixed(values: np.ndarray, width: int) -> pa.Array:
        return pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), width)

    traj = rng.normal(size=(rows, NUM_FRAMES, len(frames))).astype(np.float32)
    cols = {
        "object_id": pa.array([objects[i % num_objects] for i in range(rows)]),
        "scale_m": pa.array(np.full(rows, 0.08)), "pose_id": pa.array(np.arange(rows) % 2, pa.int32()),
        "scene": pa.array(["table"] * rows), "hand": pa.array([hand] * rows),
        "grasp_id": pa.array([i if i < half else gen_schema.GRASP_ID_STRIDE + i for i in range(rows)], pa.int64()),
        "object_pos_world_m": fixed(rng.normal(size=(rows, 3)), 3),
        "object_quat_wxyz_world": fixed(np.tile([1.0, 0, 0, 0], (rows, 1)), 4),
        "root_pos_world_m": fixed(rng.normal(size=(rows, 3)), 3),
        "root_quat_wxyz_world": fixed(np.tile([1.0, 0, 0, 0], (rows, 1)), 4),
        "joint_pos_rad": pa.ListArray.from_arrays(pa.array(np.arange(rows + 1) * dof, pa.int32()),
                                                  pa.array(rng.uniform(0, 1, rows * dof).astype(np.float32))),
        "contact_ids": pa.array([[0, 1, 2, 3]] * rows, pa.list_(pa.int32())),
        **{k: pa.array(rng.uniform(0, 0.01, rows)) for k in ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint",
                                                             "energy")},
        "round": pa.array([0 if i < half else 1 for i in range(rows)], pa.int32()),
        "source": pa.array(["seed" if i < half else "generated" for i in range(rows)]),
        "point_index": pa.array(np.arange(rows) % 256, pa.int32()),
        "frames": pa.FixedSizeListArray.from_arrays(fixed(traj, len(frames)), NUM_FRAMES),
        "key_frame": pa.array(np.full(rows, 40), pa.int32()),
        "base_quat_wxyz_world": fixed(np.tile([1.0, 0, 0, 0], (rows, 1)), 4),
        "control_hz": pa.array(np.full(rows, 20.0)), "lift_height_m": pa.array(rng.uniform(0.4, 0.5, rows)),
        "num_contact_fingers": pa.array(np.full(rows, 4), pa.int32()),
    }
    ids = gen_schema.demo_ids({k: cols[k].to_pylist() for k in ("hand", "object_id", "scale_m", "pose_id",
                                                                 "grasp_id")})
    cols["demo_id"] = pa.array(ids)
    table = pa.Table.from_pydict({f.name: cols[f.name] for f in schema}, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def run(rows: int, dof: int, tmp: Path) -> dict:
    from dexdata.export import export_lerobot
    from dexdata.release import load_release, verify_release
    from dexdata.release.stage import build_release

    work = tmp / f"work-{rows}"
    hand = "bench"
    dataset = work / "generate" / hand / "round-1" / "dataset.parquet"
    num_objects = max(2, min(1000, rows // 50))
    round_dataset(dataset, hand, dof, rows, num_objects)
    index = work / "assets" / "objects.parquet"
    index.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"object_id": [f"proc-box-{i:04d}" for i in range(num_objects)],
                             "split": ["test" if i % 5 == 0 else "train" for i in range(num_objects)]}), index)
    summary = work / "generate" / "summary.json"
    summary.write_text(json.dumps({"rounds": [
        {"hand": hand, "round": r, "size": rows // (2 - r), "new": rows // 2, "proposals": 10 * rows, "rollouts": rows,
         "proposals_kept": rows, "success_rate": 0.3, "h_mean": 2.0, "h_std": 0.1, "h_mean_100": 1.5, "h_std_100": 0.1}
        for r in (0, 1)]}))
    root = tmp / f"releases-{rows}"
    cfg = {"seed": 0, "device": "cpu", "release": {"name": "bench", "version": "0.1.0"}}
    receipt, t_build = _timed(lambda: build_release("bench", "0.1.0", root, [dataset], [], index, 0.2, work, summary,
                                                    cfg, {hand: "n/a"}, tmp / f"receipt-{rows}.json"))
    rel = Path(receipt["path"])
    # a second version on top, 10% larger: its report compares with 0.1.0 (the diversity section)
    dataset2 = work / "generate" / hand / "round-2" / "dataset.parquet"
    round_dataset(dataset2, hand, dof, rows + rows // 10, num_objects, seed=1)
    cfg2 = {**cfg, "release": {"name": "bench", "version": "0.2.0"}}
    receipt2, t_build2 = _timed(lambda: build_release("bench", "0.2.0", root, [dataset2], [], index, 0.2, work,
                                                      summary, cfg2, {hand: "n/a"}, tmp / f"receipt2-{rows}.json"))
    assert json.loads((Path(receipt2["path"]) / "meta" / "manifest.json").read_text())["previous_release"] == "0.1.0"
    problems, t_verify = _timed(lambda: verify_release(rel))
    assert problems == [], problems
    frame, t_load = _timed(lambda: load_release(rel, task="lift", hand=hand, as_pandas=True))
    assert len(frame) == rows
    _, t_export = _timed(lambda: export_lerobot(rel, tmp / f"lerobot-{rows}", hand=hand))
    size = sum(p.stat().st_size for p in rel.rglob("*") if p.is_file())
    report = (rel / "report.html").stat().st_size
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    shutil.rmtree(work)
    return {"rows": rows, "build_s": t_build, "build2_s": t_build2, "verify_s": t_verify, "load_s": t_load, "export_s": t_export,
            "size_mb": size / 2**20, "report_kb": report / 1024, "rss_gb": rss}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, nargs="+", default=[1000, 10000, 100000])
    p.add_argument("--hand-dof", type=int, default=24, help="actuated joints (Shadow: 24 in dexdata's model)")
    args = p.parse_args()
    print(f"machine: {machine()}")
    print(f"one hand, {NUM_FRAMES} frames x {6 + args.hand_dof} DoF float32 per demonstration")
    header = f"{'demos':>8} {'build s':>8} {'v2 build s':>10} {'verify s':>9} {'load s':>7} {'export s':>9} {'MB':>8} {'report KB':>10} {'peak RSS GB':>12}"
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory(prefix="dexdata-bench-release-") as d:
        for rows in args.rows:
            r = run(rows, args.hand_dof, Path(d))
            print(f"{r['rows']:>8} {r['build_s']:>8.2f} {r['build2_s']:>10.2f} {r['verify_s']:>9.2f} {r['load_s']:>7.2f} "
                  f"{r['export_s']:>9.2f} {r['size_mb']:>8.1f} {r['report_kb']:>10.0f} {r['rss_gb']:>12.2f}", flush=True)


if __name__ == "__main__":
    main()
