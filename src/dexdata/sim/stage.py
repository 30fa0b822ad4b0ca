"""The simulate stage: label every trajectory of one hand and shard in physics (lift task).

Reads ``trajectories/<hand>/<shard>.parquet`` (:mod:`dexdata.motion.schema`), builds each row's
object from its asset folder's CoACD parts at the row's scale and start pose, replays the frames
with :func:`dexdata.physics.simulate_lift` on the named physics backend (``simulate.backend``,
default ``"sapien"``) and writes ``simulate/<hand>/<shard>.parquet``: the trajectory's key columns
followed by the filter's result columns (:mod:`dexdata.sim.schema`, ``docs/simulate.md``).

With ``require`` (config ``simulate.require``) every trajectory is labelled by each engine of
:func:`dexdata.physics.engines_of` (the primary first): the table's columns stay the primary's, the
engine label columns are appended and ``success`` is the AND of the required engines
(:func:`dexdata.sim.schema.with_engine_labels`). Without it the table is what it always was.
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.io import read_parquet, write_json, write_parquet
from dexdata.motion import schema as traj_schema
from dexdata.physics import (
    DEFAULT_BACKEND,
    ArticulatedSimObject,
    ArticulationParams,
    LiftParams,
    RolloutParams,
    SimObject,
    SimParams,
    deciding_engines,
    engines_of,
    simulate_articulation_engines,
    simulate_lift_engines,
)
from dexdata.sim.schema import (
    ENGINE_LABELS_VERSION,
    SCHEMA_VERSION,
    articulation_results_schema,
    articulation_results_table,
    lift_results_schema,
    results_table,
    with_engine_labels,
)
from dexdata.grasp.hand import HandGeometry
from dexdata.motion.preview import write_preview
from dexdata.objects.items import shard_items

log = logging.getLogger(__name__)

KEY_COLUMNS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id", "task")


def read_trajectories(path: str | Path, hand: str) -> pa.Table:
    table = read_parquet(path, "trajectory table is missing (run the trajectories stage first)")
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
                   sim_cfg: dict[str, Any] | None = None, backend: str = DEFAULT_BACKEND,
                   require: Sequence[str] = (),
                   engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Label the lift trajectories of one shard; write the result table (and a summary JSON).
    ``backend``: the physics backend's name (:func:`dexdata.physics.available_backends`), the
    primary engine; ``require``: the engines whose verdicts must all say success (module doc);
    ``engine_options``: the engines' options (:func:`dexdata.physics.engine_options`), recorded in
    the table's metadata when there are any."""
    hand_dir = Path(hand_dir)
    hand = hand_dir.name
    table, rows, dirs, rollout = _task_rows(trajectories_path, hand, object_dirs, "lift", cfg)
    lift = LiftParams.from_config(cfg.get("lift", {}))
    engines = engines_of(backend, require)
    t0 = time.perf_counter()
    by_engine: dict[str, list] = {e: [] for e in engines}
    if rows:
        objects = [SimObject.from_coacd_dir(dirs[r["object_id"]] / "coacd", r["scale_m"], r["object_pos_world_m"],
                                            r["object_quat_wxyz_world"]) for r in rows]
        by_engine = simulate_lift_engines(hand_dir / "model", _trajectories(rows), objects, lift, rollout,
                                          SimParams.from_config(sim_cfg or {}), engines=engines,
                                          engine_options=engine_options)
    seconds = time.perf_counter() - t0
    results = by_engine[backend]
    res = results_table(results) if results else lift_results_schema().empty_table()
    res = _labelled(res, "lift", by_engine, backend, require)
    write_parquet(out_path, _with_keys(table, res, {
        b"dexdata.schema": b"simulate", b"dexdata.schema_version": _version(require),
        b"dexdata.lift_params": json.dumps(lift.__dict__, sort_keys=True).encode(),
        **_options_metadata(engines, engine_options)}))
    return _summarise(hand, "lift", res, by_engine, require, seconds, summary_path)


def _version(require: Sequence[str]) -> bytes:
    """The simulate tables' schema version: 1.0 without engine labels (byte-identical to before), 1.1 with."""
    return (ENGINE_LABELS_VERSION if require else SCHEMA_VERSION).encode()


def _options_metadata(engines: Sequence[str], engine_options: Mapping[str, Mapping[str, Any]] | None) -> dict:
    """``dexdata.engine_options``: the options of the engines that ran (none: no key, so the tables
    of engines without options stay byte-identical)."""
    used = {e: dict(o) for e, o in (engine_options or {}).items() if e in engines and o}
    return {b"dexdata.engine_options": json.dumps(used, sort_keys=True).encode()} if used else {}


def _labelled(res: pa.Table, task: str, by_engine: dict[str, list], backend: str, require: Sequence[str]) -> pa.Table:
    """The primary's result table, with the engine labels when ``require`` names engines."""
    if not require:
        return res
    return with_engine_labels(res, task, by_engine, deciding_engines(backend, require))


def _summarise(hand: str, task: str, res: pa.Table, by_engine: dict[str, list], require: Sequence[str],
               seconds: float, summary_path) -> dict[str, Any]:
    """Rollouts, successes (the row's ``success``: the AND of the required engines), the primary's
    failure reasons; with ``require``, each engine's successes and failure reasons too."""
    n = res.num_rows
    reasons = Counter(res.column("failure_reason").to_pylist())
    success = sum(res.column("success").to_pylist())
    summary = {"hand": hand, "task": task, "rollouts": n, "success": int(success),
               "success_rate": success / n if n else 0.0,
               "failure_reasons": dict(sorted(reasons.items())), "wall_seconds": seconds,
               "rollouts_per_s": n / seconds if n and seconds > 0 else 0.0}
    if require:
        summary["engines"] = {e: {"success": sum(r.success for r in rs),
                                  "failure_reasons": dict(sorted(Counter(r.failure_reason for r in rs).items()))}
                              for e, rs in by_engine.items()}
        summary["required_engines"] = list(dict.fromkeys(require))
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s: %d/%d %s trajectories succeeded (%s) in %.1f s", hand, summary["success"], n, task,
             summary.get("engines", dict(reasons)), seconds)
    return summary


def simulate_articulation_trajectories(hand_dir: str | Path, trajectories_path: str | Path,
                                       object_dirs: list[str | Path], cfg: dict[str, Any], out_path: str | Path,
                                       summary_path: str | Path | None = None,
                                       sim_cfg: dict[str, Any] | None = None,
                                       backend: str = DEFAULT_BACKEND,
                                       require: Sequence[str] = (),
                                       engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Label one hand's articulation trajectories (objects at the world origin, closed) on the
    physics backend ``backend`` (and every engine of ``require``, with ``engine_options``, as
    :func:`simulate_shard`)."""
    hand_dir = Path(hand_dir)
    hand = hand_dir.name
    table, rows, dirs, rollout = _task_rows(trajectories_path, hand, object_dirs, "articulation", cfg)
    params = ArticulationParams.from_config(cfg.get("articulation", {}))
    engines = engines_of(backend, require)
    t0 = time.perf_counter()
    by_engine: dict[str, list] = {e: [] for e in engines}
    if rows:
        objects = [ArticulatedSimObject(dirs[r["object_id"]], _pose(r["object_pos_world_m"], r["object_quat_wxyz_world"]))
                   for r in rows]
        by_engine = simulate_articulation_engines(hand_dir / "model", _trajectories(rows), objects, params, rollout,
                                                  SimParams.from_config(sim_cfg or {}), engines=engines,
                                          engine_options=engine_options)
    seconds = time.perf_counter() - t0
    results = by_engine[backend]
    res = articulation_results_table(results) if results else articulation_results_schema().empty_table()
    res = _labelled(res, "articulation", by_engine, backend, require)
    write_parquet(out_path, _with_keys(table, res, {
        b"dexdata.schema": b"simulate_articulation", b"dexdata.schema_version": _version(require),
        b"dexdata.articulation_params": json.dumps(params.__dict__, sort_keys=True).encode(),
        **_options_metadata(engines, engine_options)}))
    return _summarise(hand, "articulation", res, by_engine, require, seconds, summary_path)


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
        for engine, e in s.get("engines", {}).items():  # with simulate.require only
            eng = agg.setdefault("engines", {}).setdefault(engine, {"success": 0, "failure_reasons": Counter()})
            eng["success"] += e["success"]
            eng["failure_reasons"].update(e["failure_reasons"])
    for per in tasks.values():
        for agg in per.values():
            for eng in agg.get("engines", {}).values():
                eng["failure_reasons"] = dict(sorted(eng["failure_reasons"].items()))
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
    order = sorted(range(len(rows)), key=lambda i: (not labels[i]["success"], i))[:count]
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
