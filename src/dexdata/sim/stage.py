"""The simulate stage: label every trajectory of one hand and shard in physics (lift task).

Reads ``trajectories/<hand>/<shard>.parquet`` (:mod:`dexdata.motion.schema`), builds each row's
object from its asset folder's CoACD parts at the row's scale and start pose, replays the frames
with :func:`dexdata.physics.simulate_lift` on the named physics backend (``simulate.backend``,
default ``"sapien"``) and writes ``simulate/<hand>/<shard>.parquet``: the trajectory's key columns
followed by the filter's result columns (:mod:`dexdata.sim.schema`, ``docs/simulate.md``).
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.io import write_json, write_parquet
from dexdata.motion import schema as traj_schema
from dexdata.physics import (
    DEFAULT_BACKEND,
    ArticulatedSimObject,
    ArticulationParams,
    LiftParams,
    RolloutParams,
    SimObject,
    SimParams,
    simulate_articulation,
    simulate_lift,
)
from dexdata.sim.schema import (
    articulation_results_schema,
    articulation_results_table,
    lift_results_schema,
    results_table,
)
from dexdata.grasp.hand import HandGeometry
from dexdata.motion.preview import write_preview
from dexdata.objects.items import shard_items

log = logging.getLogger(__name__)

KEY_COLUMNS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id", "task")


def read_trajectories(path: str | Path, hand: str) -> pa.Table:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: trajectory table is missing (run the trajectories stage first)")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
        raise ValueError(f"{path}: not a readable Parquet file ({exc})") from exc
    names = traj_schema.frame_names_of(table.schema)
    if set(names) != {hand}:
        raise ValueError(f"{path}: trajectories of hands {sorted(names)}, expected {hand!r}")
    return table


def _task_rows(trajectories_path: str | Path, hand: str, object_dirs: list[str | Path], task: str,
               cfg: dict[str, Any]):
    """The trajectory table of one hand, its rows (all of ``task``), object folders by id, and the
    rollout parameters (control rate from the table)."""
    table = read_trajectories(trajectories_path, hand)
    rows = table.to_pylist()
    other = sorted({r["task"] for r in rows} - {task})
    if other:
        raise ValueError(f"{trajectories_path}: expected {task} trajectories only, found tasks {other}")
    dirs = {Path(d).name: Path(d) for d in object_dirs}
    missing = sorted({r["object_id"] for r in rows} - set(dirs))
    if missing:
        raise ValueError(f"{trajectories_path}: trajectories of objects whose folders were not given: {missing[:5]}")
    rates = {float(r["control_hz"]) for r in rows} or {25.0}
    if len(rates) != 1:
        raise ValueError(f"{trajectories_path}: mixed control rates {sorted(rates)}")
    rollout = RolloutParams.from_config({**cfg.get("rollout", {}), "control_hz": rates.pop()})
    return table, rows, dirs, rollout


def _trajectories(rows: list[dict]) -> list[dict]:
    return [{"frames": np.asarray(r["frames"], dtype=np.float32), "key_frame": r["key_frame"],
             "base_pose_world": _pose([0.0, 0.0, 0.0], r["base_quat_wxyz_world"])} for r in rows]


def _with_keys(table: pa.Table, results: pa.Table, metadata: dict[bytes, bytes]) -> pa.Table:
    """The trajectory key columns followed by the result columns (without trajectory_index)."""
    out = pa.table({c: table.column(c) for c in KEY_COLUMNS})
    for name in results.column_names:
        if name != "trajectory_index":
            out = out.append_column(results.schema.field(name), results.column(name))
    return out.replace_schema_metadata(metadata)


def simulate_shard(hand_dir: str | Path, trajectories_path: str | Path, object_dirs: list[str | Path],
                   cfg: dict[str, Any], out_path: str | Path, summary_path: str | Path | None = None,
                   sim_cfg: dict[str, Any] | None = None, backend: str = DEFAULT_BACKEND) -> dict[str, Any]:
    """Label the lift trajectories of one shard; write the result table (and a summary JSON).
    ``backend``: the physics backend's name (:func:`dexdata.physics.available_backends`)."""
    hand_dir = Path(hand_dir)
    hand = hand_dir.name
    table, rows, dirs, rollout = _task_rows(trajectories_path, hand, object_dirs, "lift", cfg)
    lift = LiftParams.from_config(cfg.get("lift", {}))
    t0 = time.perf_counter()
    results = []
    if rows:
        objects = [SimObject.from_coacd_dir(dirs[r["object_id"]] / "coacd", r["scale_m"], r["object_pos_world_m"],
                                            r["object_quat_wxyz_world"]) for r in rows]
        results = simulate_lift(hand_dir / "model", _trajectories(rows), objects, lift, rollout,
                                SimParams.from_config(sim_cfg or {}), backend=backend)
    seconds = time.perf_counter() - t0
    res = results_table(results) if results else lift_results_schema().empty_table()
    write_parquet(out_path, _with_keys(table, res, {
        b"dexdata.schema": b"simulate", b"dexdata.schema_version": b"1.0",
        b"dexdata.lift_params": json.dumps(lift.__dict__, sort_keys=True).encode()}))
    return _summarise(hand, "lift", results, seconds, summary_path)


def _summarise(hand: str, task: str, results, seconds: float, summary_path) -> dict[str, Any]:
    reasons = Counter(r.failure_reason for r in results)
    summary = {"hand": hand, "task": task, "rollouts": len(results), "success": int(reasons.get("ok", 0)),
               "success_rate": reasons.get("ok", 0) / len(results) if results else 0.0,
               "failure_reasons": dict(sorted(reasons.items())), "wall_seconds": seconds,
               "rollouts_per_s": len(results) / seconds if results and seconds > 0 else 0.0}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s: %d/%d %s trajectories succeeded (%s) in %.1f s", hand, summary["success"], len(results), task,
             dict(reasons), seconds)
    return summary


def simulate_articulation_trajectories(hand_dir: str | Path, trajectories_path: str | Path,
                                       object_dirs: list[str | Path], cfg: dict[str, Any], out_path: str | Path,
                                       summary_path: str | Path | None = None,
                                       sim_cfg: dict[str, Any] | None = None,
                                       backend: str = DEFAULT_BACKEND) -> dict[str, Any]:
    """Label one hand's articulation trajectories (objects at the world origin, closed) on the
    physics backend ``backend``."""
    hand_dir = Path(hand_dir)
    hand = hand_dir.name
    table, rows, dirs, rollout = _task_rows(trajectories_path, hand, object_dirs, "articulation", cfg)
    params = ArticulationParams.from_config(cfg.get("articulation", {}))
    t0 = time.perf_counter()
    results = []
    if rows:
        objects = [ArticulatedSimObject(dirs[r["object_id"]], _pose(r["object_pos_world_m"], r["object_quat_wxyz_world"]))
                   for r in rows]
        results = simulate_articulation(hand_dir / "model", _trajectories(rows), objects, params, rollout,
                                        SimParams.from_config(sim_cfg or {}), backend=backend)
    seconds = time.perf_counter() - t0
    res = articulation_results_table(results) if results else articulation_results_schema().empty_table()
    write_parquet(out_path, _with_keys(table, res, {
        b"dexdata.schema": b"simulate_articulation", b"dexdata.schema_version": b"1.0",
        b"dexdata.articulation_params": json.dumps(params.__dict__, sort_keys=True).encode()}))
    return _summarise(hand, "articulation", results, seconds, summary_path)


def combine_simulate_summaries(paths: list[str | Path], out_path: str | Path) -> dict[str, Any]:
    """Per task and hand: rollouts, successes, success rate, failure reasons, rollouts per second
    (``{"lift": {"shadow": {...}}, "articulation": {...}}``)."""
    tasks: dict[str, dict[str, Any]] = {}
    for p in map(Path, paths):
        s = json.loads(p.read_text())
        per = tasks.setdefault(s["task"], {})
        agg = per.setdefault(s["hand"], {"rollouts": 0, "success": 0, "failure_reasons": Counter(),
                                   "wall_seconds": 0.0, "shards": 0})
        agg["rollouts"] += s["rollouts"]
        agg["success"] += s["success"]
        agg["failure_reasons"].update(s["failure_reasons"])
        agg["wall_seconds"] += s["wall_seconds"]
        agg["shards"] += 1
    for per in tasks.values():
        for agg in per.values():
            agg["success_rate"] = agg["success"] / agg["rollouts"] if agg["rollouts"] else 0.0
            agg["rollouts_per_s"] = agg["rollouts"] / agg["wall_seconds"] if agg["wall_seconds"] > 0 else 0.0
            agg["failure_reasons"] = dict(sorted(agg["failure_reasons"].items()))
    write_json(out_path, tasks)
    return tasks


def preview(hand_dir: str | Path, trajectory_paths: list[str | Path], result_paths: list[str | Path],
            object_dirs: list[str | Path], grasp_cfg: dict[str, Any], reach_frames: int, count: int,
            out_path: str | Path) -> Path:
    """PNG of up to ``count`` trajectories of one hand (successes first), their labels as titles."""
    hand = HandGeometry.load(hand_dir, "cpu")
    rows, labels = [], []
    for tp, rp in zip(trajectory_paths, result_paths):
        t = pq.read_table(tp).to_pylist()
        r = pq.read_table(rp).to_pylist()
        rows += t
        labels += r
    order = sorted(range(len(rows)), key=lambda i: (labels[i]["failure_reason"] != "ok", i))[:count]
    items = shard_items([Path(d) for d in object_dirs], list(grasp_cfg["scales"]), grasp_cfg["scene"],
                        int(grasp_cfg["poses_per_scale"]))
    mesh = {(it.object_id, it.scale_m, it.pose_id): it.mesh_world for it in items}
    chosen = [rows[i] for i in order]
    frames = (np.array([r["frames"] for r in chosen], dtype=np.float32) if chosen
              else np.zeros((0, 1, 6 + hand.num_dof), np.float32))
    if not chosen:
        log.warning("%s: no trajectories to preview in %s", hand.name, [str(p) for p in trajectory_paths])
    titles = [f"{r['object_id']} @ {r['scale_m']:g} m: {labels[i]['failure_reason']}, "
              f"lift {labels[i]['lift_height_m']:.2f} m" for r, i in zip(chosen, order)]
    end_motion = [_pose(labels[i]["final_object_pos_world_m"], labels[i]["final_object_quat_wxyz"])
                  @ np.linalg.inv(_pose(r["object_pos_world_m"], r["object_quat_wxyz_world"]))
                  for r, i in zip(chosen, order)]
    return write_preview(hand, frames, np.array([r["key_frame"] for r in chosen]), reach_frames,
                         [mesh[(r["object_id"], r["scale_m"], r["pose_id"])] for r in chosen], titles, out_path,
                         end_motion, np.array([r["base_quat_wxyz_world"] for r in chosen]).reshape(-1, 4))


def _pose(pos, quat_wxyz) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    t = np.eye(4)
    w, x, y, z = quat_wxyz
    t[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    t[:3, 3] = pos
    return t
