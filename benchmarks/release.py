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

    python benchmarks/release.py --storage data/releases/dexdata-default/0.1.0 --demos 100000

Storage: bytes per demonstration of each task and hand's data files (the given release may be of
format 1.x or 2.x: its rows are read through ``trajectory_frames``), three ways: ``before`` (the
writer before issue #16: zstd, pyarrow's default dictionary on every column, a variable-size
key_joint_pos_rad, the trajectory frame-major), ``frame-major`` (format 1.x: the encodings of
``dexdata.release.schema.write_options``, the trajectory N_frames x N_DOF as ``trajectory``) and
``format 2.0`` (``dexdata.release.stage.write_parts`` now: the same encodings, the trajectory
joint-major as ``trajectory_by_dof``), first on the given release's own rows, then on ``--demos``
synthetic demonstrations in the release's task/hand proportions: rows resampled with replacement
from that task and hand's real rows, each copy moved by one constant offset per DoF (root x, y,
z: sd 10 mm; angles and key joints: sd 0.02 rad; the object 10 mm; energies x lognormal(0.1)),
so approach, hold and lift phases keep the planner's piecewise shape. The frame-major and format
2.0 files are read back and compared bit for bit with the rows written (and their frames with
each other). One lossy option, not the format: ``float16`` (format 2.0 with the trajectory and
key joints as float16: max error printed in m and rad).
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
# the release writer before issue #16 (dexdata.release.stage.write_parts at commit 28da7b1)
LEGACY_OPTIONS = {"compression": "zstd", "write_statistics": True}
ROWS_PER_GROUP = 4096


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
    _, t_load_unverified = _timed(lambda: load_release(rel, task="lift", hand=hand, as_pandas=True, verify=False))
    _, t_export = _timed(lambda: export_lerobot(rel, tmp / f"lerobot-{rows}", hand=hand))
    size = sum(p.stat().st_size for p in rel.rglob("*") if p.is_file())
    report = (rel / "report.html").stat().st_size
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    shutil.rmtree(work)
    return {"rows": rows, "build_s": t_build, "build2_s": t_build2, "verify_s": t_verify, "load_s": t_load,
            "load_unverified_s": t_load_unverified, "export_s": t_export,
            "size_mb": size / 2**20, "report_kb": report / 1024, "rss_gb": rss}


def _numpy(col: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A (nested) fixed-size list column as one numpy array, shape (rows, *widths)."""
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    shape = [len(arr)]
    while pa.types.is_fixed_size_list(arr.type):
        shape.append(arr.type.list_size)
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(shape)


def _nested(values: np.ndarray, value_type: pa.DataType | None = None) -> pa.Array:
    """The inverse of :func:`_numpy`: (rows, *widths) -> nested fixed-size lists."""
    arr = pa.array(values.reshape(-1), value_type)
    for width in reversed(values.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, width)
    return arr


def _replace(table: pa.Table, name: str, values: pa.Array, field: pa.Field | None = None) -> pa.Table:
    i = table.schema.get_field_index(name)
    return table.set_column(i, field or table.schema.field(name), values)


def release_tables(release: Path) -> dict[tuple[str, str], pa.Table]:
    """Each task and hand's rows in the current release schema (format 2.x: the trajectory
    joint-major, key joints fixed-size), from a release of format 1.x or 2.x."""
    from dexdata.release import schema as rel_schema

    out = {}
    for folder in sorted(p for p in (release / "data").glob("*/*") if p.is_dir()):
        t = pq.read_table(sorted(folder.glob("part-*.parquet")))
        (hand, joints), = json.loads(t.schema.metadata[b"dexdata.joint_names"]).items()
        frames = json.loads(t.schema.metadata[b"dexdata.frame_names"])[hand]
        name, num_frames, _ = rel_schema.trajectory_layout(t.schema, str(folder))
        if name != rel_schema.TRAJECTORY:  # a format 1.x release: frame-major
            t = t.set_column(t.schema.get_field_index(name), rel_schema.TRAJECTORY,
                             rel_schema.by_dof(_nested(rel_schema.trajectory_frames(t)), str(folder)))
        schema = rel_schema.release_schema(hand, joints, frames, num_frames, "engines" in t.schema.names)
        out[(folder.parent.name, folder.name)] = t.cast(schema)
    return out


def frame_major(table: pa.Table) -> pa.Table:
    """Format 2.x rows with the trajectory frame-major instead, as format 1.x stored it
    (``trajectory``, N_frames x N_DOF, in the same place)."""
    from dexdata.release import schema as rel_schema

    frames = rel_schema.trajectory_frames(table)
    i = table.schema.get_field_index(rel_schema.TRAJECTORY)
    field = pa.field(rel_schema.FRAME_MAJOR_TRAJECTORY, pa.list_(pa.list_(pa.float32(), frames.shape[2]),
                                                                 frames.shape[1]))
    return table.set_column(i, field, _nested(frames))


def synthetic(table: pa.Table, n: int, rng: np.random.Generator) -> pa.Table:
    """``n`` demonstrations resampled from ``table``'s rows, each moved by one offset per DoF (module doc)."""
    from dexdata.release import schema as rel_schema

    idx = rng.integers(0, table.num_rows, n)
    t = table.take(pa.array(idx))
    traj = rel_schema.trajectory_frames(t)  # (n, N_frames, N_DOF)
    offset = np.concatenate([rng.normal(0, 0.01, (n, 1, 3)), rng.normal(0, 0.02, (n, 1, traj.shape[2] - 3))], axis=2)
    moved = _nested((traj.astype(np.float64) + offset).astype(np.float32))
    t = _replace(t, rel_schema.TRAJECTORY, rel_schema.by_dof(moved, "synthetic"))
    key = _numpy(t.column("key_joint_pos_rad")).astype(np.float64) + offset[:, 0, 6:]
    t = _replace(t, "key_joint_pos_rad", _nested(key.astype(np.float32)))
    for name, sd in (("key_root_pos_world_m", None), ("object_pos_world_m", 0.01)):
        v = _numpy(t.column(name))
        t = _replace(t, name, _nested(v + (offset[:, 0, :3] if sd is None else rng.normal(0, sd, v.shape))))
    for name in ("e_task", "e_dis", "e_sdf", "e_self", "e_joint"):
        v = t.column(name).to_numpy()
        t = _replace(t, name, pa.array(v * np.exp(rng.normal(0, 0.1, n))))
    ids = [d.rsplit("/", 1)[0] + f"/{10_000_000 + i}" for i, d in enumerate(t.column("demo_id").to_pylist())]
    return _replace(t, "demo_id", pa.array(ids))


def _bits(col: pa.ChunkedArray) -> np.ndarray | list:
    arr = col.combine_chunks()
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    if pa.types.is_floating(arr.type):
        v = arr.to_numpy(zero_copy_only=False)
        return v.view({2: np.uint16, 4: np.uint32, 8: np.uint64}[v.itemsize])
    return arr.to_pylist()


def _lossless(written: pa.Table, read: pa.Table) -> bool:
    if read.schema.names != written.schema.names or read.num_rows != written.num_rows:
        return False
    for name in written.schema.names:
        a, b = _bits(written.column(name)), _bits(read.column(name))
        if not (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b):
            return False
    return True


def _legacy(table: pa.Table) -> pa.Table:
    """The table as the writer before issue #16 stored it (key joints a variable-size list)."""
    key = table.schema.field("key_joint_pos_rad")
    return table.cast(table.schema.set(table.schema.get_field_index(key.name),
                                       key.with_type(pa.list_(pa.float32()))))


def _write_size(table: pa.Table, path: Path) -> tuple[float, float]:
    """Bytes of ``table`` written as one release file (write_options, row groups of ROWS_PER_GROUP) and
    the seconds it took."""
    from dexdata.release import schema as rel_schema

    _, seconds = _timed(lambda: pq.write_table(table, path, row_group_size=ROWS_PER_GROUP,
                                               **rel_schema.write_options(table.schema)))
    return path.stat().st_size, seconds


def measure(table: pa.Table, tmp: Path) -> dict:
    """Bytes per demonstration of one task and hand's rows (format 2.x): before, frame-major, format 2.0
    (the release's writer) and the float16 option."""
    from dexdata.release import schema as rel_schema
    from dexdata.release.stage import write_parts

    n = table.num_rows
    tmp.mkdir(parents=True, exist_ok=True)
    sorted_rows = table.sort_by("demo_id")
    fm_rows = frame_major(sorted_rows)
    before = tmp / "before.parquet"
    _, t_before = _timed(lambda: pq.write_table(_legacy(fm_rows), before, row_group_size=ROWS_PER_GROUP,
                                                **LEGACY_OPTIONS))
    fm_bytes, t_fm = _write_size(fm_rows, tmp / "frame-major.parquet")
    parts, t_after = _timed(lambda: write_parts(table, tmp / "after", ROWS_PER_GROUP, 100_000))
    back, t_read = _timed(lambda: pq.read_table(parts))
    after = sum(p.stat().st_size for p in parts)
    meta = pq.ParquetFile(parts[0]).metadata
    traj_col = table.schema.names.index(rel_schema.TRAJECTORY)
    traj_bytes = sum(meta.row_group(g).column(traj_col).total_compressed_size for g in range(meta.num_row_groups))
    fm_back = pq.read_table(tmp / "frame-major.parquet")
    frames = rel_schema.trajectory_frames(sorted_rows)  # (rows, N_frames, N_DOF)
    same_frames = np.array_equal(rel_schema.trajectory_frames(back).view(np.uint32), frames.view(np.uint32)) and \
        np.array_equal(rel_schema.trajectory_frames(fm_back).view(np.uint32), frames.view(np.uint32))
    # float16 (lossy): format 2.0 with the trajectory and key joints as float16
    by_dof = _numpy(sorted_rows.column(rel_schema.TRAJECTORY))  # (rows, N_DOF, N_frames)
    key = _numpy(sorted_rows.column("key_joint_pos_rad"))
    f16 = _replace(sorted_rows, rel_schema.TRAJECTORY, _nested(by_dof.astype(np.float16), pa.float16()),
                   pa.field(rel_schema.TRAJECTORY, pa.list_(pa.list_(pa.float16(), by_dof.shape[2]), by_dof.shape[1])))
    f16 = _replace(f16, "key_joint_pos_rad", _nested(key.astype(np.float16), pa.float16()),
                   pa.field("key_joint_pos_rad", pa.list_(pa.float16(), key.shape[1])))
    f16_bytes, _ = _write_size(f16, tmp / "float16.parquet")
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, left out by nanmax
        err = np.abs(frames.astype(np.float16).astype(np.float64) - frames)
        err_key = np.abs(key.astype(np.float16).astype(np.float64) - key)
    out = {"demos": n, "raw_traj": frames[0].nbytes if n else 0, "before": before.stat().st_size / n,
           "frame_major": fm_bytes / n, "after": after / n, "traj": traj_bytes / n,
           "footer": meta.serialized_size / n, "float16": f16_bytes / n,
           "f16_err_m": float(np.nanmax(err[:, :, :3])), "f16_err_rad": float(max(np.nanmax(err[:, :, 3:]),
                                                                                  np.nanmax(err_key))),
           "lossless": _lossless(sorted_rows, back) and _lossless(fm_rows, fm_back) and same_frames,
           "write_before_s": t_before, "write_frame_major_s": t_fm, "write_after_s": t_after, "read_after_s": t_read}
    shutil.rmtree(tmp / "after")
    return out


def storage(release: Path, demos: int, seed: int) -> None:
    print(f"machine: {machine()}")
    print(f"release: {release}")
    real = release_tables(release)
    total = sum(t.num_rows for t in real.values())
    header = (f"{'rows':<10} {'task/hand':<19} {'demos':>7} {'raw traj B':>10} {'before B':>9} "
              f"{'frame-major B':>13} {'format 2.0 B':>12} {'saved':>6} {'traj B':>7} {'footer B':>8} "
              f"{'float16 B':>9} {'f16 max m':>9} {'f16 max rad':>11} {'lossless':>8} "
              f"{'write s before/frame-major/2.0':>31} {'read s':>6}")
    print("bytes per demonstration (B = bytes / demonstration, whole files; saved: format 2.0 against before; "
          "traj B: format 2.0's trajectory column pages; footer B: format 2.0's Parquet footer)")
    print(header)
    print("-" * len(header))
    rng = np.random.default_rng(seed)
    for label, tables in (("release", real), (f"synthetic", None)):
        for key, t in sorted(real.items()):
            if tables is None:
                t = synthetic(t, max(1, round(demos * t.num_rows / total)), rng)
            with tempfile.TemporaryDirectory(prefix="dexdata-bench-storage-") as d:
                r = measure(t, Path(d))
            times = f"{r['write_before_s']:.2f}/{r['write_frame_major_s']:.2f}/{r['write_after_s']:.2f}"
            print(f"{label:<10} {'/'.join(key):<19} {r['demos']:>7} {r['raw_traj']:>10} {r['before']:>9.0f} "
                  f"{r['frame_major']:>13.0f} {r['after']:>12.0f} {1 - r['after'] / r['before']:>6.0%} "
                  f"{r['traj']:>7.0f} {r['footer']:>8.0f} {r['float16']:>9.0f} {r['f16_err_m']:>9.1e} "
                  f"{r['f16_err_rad']:>11.1e} {str(r['lossless']):>8} {times:>31} {r['read_after_s']:>6.2f}",
                  flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, nargs="+", default=[1000, 10000, 100000])
    p.add_argument("--hand-dof", type=int, default=24, help="actuated joints (Shadow: 24 in dexdata's model)")
    p.add_argument("--storage", type=Path, help="a published release: measure bytes per demonstration (module doc)")
    p.add_argument("--demos", type=int, default=100_000, help="--storage: synthetic demonstrations in all")
    p.add_argument("--seed", type=int, default=0, help="--storage: the resampling's seed")
    args = p.parse_args()
    if args.storage:
        storage(args.storage, args.demos, args.seed)
        return
    print(f"machine: {machine()}")
    print(f"one hand, {NUM_FRAMES} frames x {6 + args.hand_dof} DoF float32 per demonstration")
    header = f"{'demos':>8} {'build s':>8} {'v2 build s':>10} {'verify s':>9} {'load s':>7} {'load -v s':>9} {'export s':>9} {'MB':>8} {'report KB':>10} {'peak RSS GB':>12}"
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory(prefix="dexdata-bench-release-") as d:
        for rows in args.rows:
            r = run(rows, args.hand_dof, Path(d))
            print(f"{r['rows']:>8} {r['build_s']:>8.2f} {r['build2_s']:>10.2f} {r['verify_s']:>9.2f} {r['load_s']:>7.2f} "
                  f"{r['load_unverified_s']:>9.2f} {r['export_s']:>9.2f} {r['size_mb']:>8.1f} {r['report_kb']:>10.0f} {r['rss_gb']:>12.2f}", flush=True)


if __name__ == "__main__":
    main()
