"""The trajectories stage: every seed grasp of one hand and shard -> a lift demonstration."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from scipy.spatial.transform import Rotation

from dexdata.grasp.articulation import load_articulated_scene
from dexdata.grasp.hand import HandGeometry
from dexdata.io import read_parquet, write_json, write_parquet
from dexdata.motion import schema as traj_schema
from dexdata.motion.articulation import OpeningParams, plan_articulation
from dexdata.motion.lift import ROOT_NAMES, KeyPoses, LiftTrajectoryParams, empty_plan, plan_lift
from dexdata.objects.items import shard_items, table_mesh
from dexdata.seeding import make_rng

log = logging.getLogger(__name__)


def read_seed_grasps(path: str | Path, hand: str) -> pa.Table:
    """The seed table of one shard, checked to be this hand's."""
    table = read_parquet(path, "seed grasp table is missing (run the seed stage first)")
    hands = set(table.column("hand").to_pylist()) if "hand" in table.column_names else {hand}
    if hands - {hand}:
        raise ValueError(f"{path}: grasps of hands {sorted(hands - {hand})}, expected only {hand!r}")
    return table


def _key_poses(grasps: list[dict]) -> KeyPoses:
    """Key poses from rows of a seed grasp (or articulation key-pose) table."""
    quat = np.array([g["root_quat_wxyz_world"] for g in grasps], dtype=float).reshape(-1, 4)
    return KeyPoses(np.array([g["root_pos_world_m"] for g in grasps], dtype=float).reshape(-1, 3),
                    Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_matrix(),
                    np.array([g["joint_pos_rad"] for g in grasps], dtype=float))


def _write_trajectories(hand: HandGeometry, task: str, keys: dict[str, list], plan: dict[str, np.ndarray],
                        params: LiftTrajectoryParams, seconds: float, out_path: str | Path,
                        summary_path: str | Path | None) -> dict[str, Any]:
    """The trajectory table (key columns ``keys`` + the plan), validated, and its summary."""
    n = len(plan["frames"])
    schema = traj_schema.trajectory_schema({hand.name: list(ROOT_NAMES) + list(hand.joint_names)}, params.num_frames)
    cols = {**keys, "task": [task] * n, "frames": [f.tolist() for f in plan["frames"]],
            "key_frame": np.asarray(plan["key_frame"]).tolist(),
            "base_quat_wxyz_world": np.asarray(plan["base_quat_wxyz_world"], float).reshape(-1, 4).tolist(),
            "control_hz": [params.control_hz] * n, "pregrasp_clear": np.asarray(plan["pregrasp_clear"]).tolist(),
            "max_reach_penetration_m": np.asarray(plan["max_reach_penetration_m"], float).tolist()}
    table = pa.Table.from_pydict(cols, schema=schema)
    errors = traj_schema.validate_table(table, schema)
    if errors:
        raise ValueError("; ".join(errors))
    write_parquet(out_path, table)
    summary = {"hand": hand.name, "task": task, "trajectories": n, "seconds": seconds,
               "pregrasp_clear": int(np.sum(plan["pregrasp_clear"])),
               "max_reach_penetration_m": float(np.max(plan["max_reach_penetration_m"])) if n else 0.0}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s: %d %s trajectories in %.1f s", hand.name, n, task, seconds)
    return summary


def run_trajectory_shard(hand_dir: str | Path, seed_path: str | Path, object_dirs: list[str | Path],
                         grasp_cfg: dict[str, Any], traj_cfg: dict[str, Any], seed: int, device: str,
                         out_path: str | Path, summary_path: str | Path | None = None,
                         only_given_objects: bool = False) -> dict[str, Any]:
    """Plan a lift trajectory for every grasp of ``seed_path``; write the trajectory table.
    ``only_given_objects``: ``seed_path`` holds grasps of more objects (a round's proposals); plan
    those of ``object_dirs``' objects (one shard), with a random stream of the output's own."""
    params = LiftTrajectoryParams.from_config(traj_cfg.get("lift", {}))
    hand = HandGeometry.load(hand_dir, device)
    grasps = read_seed_grasps(seed_path, hand.name).to_pylist()
    scene = grasp_cfg["scene"]
    items = shard_items([Path(d) for d in object_dirs], list(grasp_cfg["scales"]), scene,
                        int(grasp_cfg["poses_per_scale"]))
    index = {(it.object_id, it.scale_m, it.pose_id): k for k, it in enumerate(items)}
    stream = Path(seed_path).stem
    if only_given_objects:
        given = {it.object_id for it in items}
        grasps = [g for g in grasps if g["object_id"] in given]
        stream = f"{stream}/{Path(out_path).stem}"
    missing = sorted({(g["object_id"], g["scale_m"], g["pose_id"]) for g in grasps} - set(index))
    if missing:
        raise ValueError(f"{seed_path}: grasps of objects not in this shard's assets: {missing[:5]}")
    t0 = time.perf_counter()
    plan = empty_plan(hand, params)
    if grasps:
        rng = make_rng(seed, "trajectory", "lift", hand.name, stream)
        plan = plan_lift(hand, _key_poses(grasps), [it.mesh_world for it in items],
                         np.array([index[(g["object_id"], g["scale_m"], g["pose_id"])] for g in grasps]),
                         table_mesh() if scene == "table" else None, rng, params)
    keys = {f.name: [g[f.name] for g in grasps] for f in traj_schema.KEY_FIELDS if f.name != "task"}
    return _write_trajectories(hand, "lift", keys, plan, params, time.perf_counter() - t0, out_path, summary_path)


def run_articulation_trajectories(hand_dir: str | Path, seed_path: str | Path, object_dirs: list[str | Path],
                                  traj_cfg: dict[str, Any], arti_cfg: dict[str, Any], seed: int, device: str,
                                  out_path: str | Path, summary_path: str | Path | None = None) -> dict[str, Any]:
    """An opening trajectory for every articulation key pose of one hand (one table)."""
    params = LiftTrajectoryParams.from_config(traj_cfg.get("lift", {}))
    opening = OpeningParams.from_config(arti_cfg.get("opening", {}))
    hand = HandGeometry.load(hand_dir, device)
    grasps = read_seed_grasps(seed_path, hand.name).to_pylist()
    dirs = {Path(d).name: Path(d) for d in object_dirs}
    missing = sorted({g["object_id"] for g in grasps} - set(dirs))
    if missing:
        raise ValueError(f"{seed_path}: key poses of articulated objects not given: {missing[:5]}")
    t0 = time.perf_counter()
    # every row belongs to one object and is filled by its plan
    plan = {k: np.zeros((len(grasps), *v.shape[1:]), v.dtype) for k, v in empty_plan(hand, params).items()}
    for object_id in sorted({g["object_id"] for g in grasps}):
        rows = [i for i, g in enumerate(grasps) if g["object_id"] == object_id]
        out = plan_articulation(hand, _key_poses([grasps[i] for i in rows]), load_articulated_scene(dirs[object_id]),
                                make_rng(seed, "trajectory", "articulation", hand.name, object_id), params, opening)
        for k in plan:
            plan[k][rows] = out[k]
    n = len(grasps)
    keys = {"object_id": [g["object_id"] for g in grasps], "scale_m": [1.0] * n, "pose_id": [-1] * n,
            "hand": [hand.name] * n, "grasp_id": [g["grasp_id"] for g in grasps],
            "object_pos_world_m": [[0.0, 0.0, 0.0]] * n, "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n}
    return _write_trajectories(hand, "articulation", keys, plan, params, time.perf_counter() - t0, out_path,
                               summary_path)
