"""The seed stage: optimise grasps for one hand and one shard of objects, keep the good ones.

Items are (object, scale, stable pose) for table-top scenes (the object resting in that pose on
the table, which is a scene mesh) or (object, scale) in free space. Every item gets
``grasps_per_item`` starts (:mod:`dexdata.grasp.init`); all items of the shard are optimised
together in batches of at most ``batch_size`` grasps (:mod:`dexdata.grasp.optimizer`). Grasps whose
state became non-finite are dropped (counted in the log and the summary); the rest are kept when
every threshold in ``keep`` holds. Kept grasps get the metrics of :mod:`dexdata.metrics` and are
written as one Parquet file (schema :mod:`dexdata.grasp.schema`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch
import trimesh

from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.energy import TERMS, EnergyWeights, GraspEnergy
from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz, rot6d_to_matrix
from dexdata.grasp.init import InitParams, initial_poses
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.io import write_json, write_parquet
from dexdata.objects import folders
from dexdata.seeding import derive_seed, make_rng

log = logging.getLogger(__name__)

TABLE_HALF_EXTENTS_M = (0.5, 0.5, 0.01)


@dataclass(frozen=True)
class Item:
    """One (object, scale, pose) whose grasps are optimised together."""

    object_id: str
    scale_m: float
    pose_id: int
    mesh_world: trimesh.Trimesh  # object posed in the world frame, metres
    object_pos_world: np.ndarray  # (3,)
    object_quat_wxyz_world: np.ndarray  # (4,)


def table_mesh() -> trimesh.Trimesh:
    """The table as a scene mesh: a thin box whose top face is z = 0."""
    box = trimesh.creation.box(extents=2 * np.asarray(TABLE_HALF_EXTENTS_M))
    box.apply_translation([0, 0, -TABLE_HALF_EXTENTS_M[2]])
    return box


def shard_items(object_dirs: list[Path], scales_m: list[float], scene: str, poses_per_scale: int) -> list[Item]:
    """The items of a shard: accepted objects, the configured scales, their first stable poses."""
    items = []
    for d in object_dirs:
        prep = folders.read_status(d / "prepared", "prepared")
        stable = folders.read_status(d / "stable", "stable")
        if prep["status"] != "ok" or stable["status"] != "ok":
            continue
        unit = folders.load_unit_mesh(d / "prepared")
        poses = pq.read_table(d / "stable" / folders.POSES_FILE).to_pylist()
        for scale in scales_m:
            if scene == "free":
                mesh = unit.copy()
                mesh.apply_scale(scale)
                items.append(Item(prep["object_id"], float(scale), -1, mesh, np.zeros(3), np.array([1.0, 0, 0, 0])))
                continue
            good = [p for p in poses if p["scale_m"] == scale and p["stable"]][:poses_per_scale]
            for p in good:
                t = np.eye(4)
                w, x, y, z = p["quat_wxyz_table"]
                t[:3, :3] = trimesh.transformations.quaternion_matrix([w, x, y, z])[:3, :3]
                t[:3, 3] = p["pos_table_m"]
                mesh = unit.copy()
                mesh.apply_scale(scale)
                mesh.apply_transform(t)
                items.append(Item(prep["object_id"], float(scale), int(p["pose_id"]), mesh,
                                  np.asarray(p["pos_table_m"], float), np.asarray(p["quat_wxyz_table"], float)))
    return items


def _keep_mask(terms: dict[str, torch.Tensor], keep: dict[str, float], section: str = "grasp.keep") -> torch.Tensor:
    """Grasps whose every listed term ``max_<term>`` is at most its limit (``section`` names the
    config block in the error for an unknown term)."""
    mask = torch.ones_like(terms["energy"], dtype=torch.bool)
    for key, limit in keep.items():
        term = key.removeprefix("max_")
        if term not in terms:
            raise ValueError(f"{section}: unknown term {key!r} (known: max_{', max_'.join(terms)})")
        mask &= terms[term] <= float(limit)
    return mask


def optimise_items(hand: HandGeometry, items: list[Item], cfg: dict[str, Any], seed: int,
                   scene: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Optimise every item's grasps; returns per-grasp columns (numpy) and a summary."""
    from dexdata.kernels.meshes import MeshBank

    n_per = int(cfg["grasps_per_item"])
    init_params = InitParams.from_config(cfg.get("init", {}))
    anneal = AnnealingParams.from_config({**cfg.get("annealing", {}), "steps": int(cfg["steps"])})
    weights = EnergyWeights.from_config(cfg.get("weights", {}))
    batch_items = max(1, int(cfg["batch_size"]) // n_per)
    cols: dict[str, list] = {k: [] for k in ("item", "root_pos", "root_rot", "q", "contacts", "valid", *TERMS, "energy")}
    summary = {"items": len(items), "started": 0, "non_finite": 0, "seconds_optimise": 0.0, "accept_rate": []}
    for start in range(0, len(items), batch_items):
        chunk = items[start:start + batch_items]
        meshes = [it.mesh_world for it in chunk] + ([table_mesh()] if scene == "table" else [])
        bank = MeshBank.from_trimesh(meshes, hand.device)
        inits = []
        for k, it in enumerate(chunk):
            rng = make_rng(seed, "grasp_init", hand.name, it.object_id, f"{it.scale_m:g}", it.pose_id)
            inits.append(initial_poses(hand, it.mesh_world.convex_hull, n_per, rng, init_params, scene == "table"))
        x0 = {k: torch.cat([i[k] for i in inits]) for k in inits[0]}
        obj_index = torch.arange(len(chunk), device=hand.device, dtype=torch.int32).repeat_interleave(n_per)
        scene_idx = torch.arange(len(chunk), len(meshes), device=hand.device, dtype=torch.int32)
        origin = torch.as_tensor(np.stack([it.object_pos_world for it in chunk]), device=hand.device,
                                 dtype=torch.float32).repeat_interleave(n_per, dim=0)
        energy = GraspEnergy(hand, bank, obj_index, scene_idx, origin, weights, float(cfg["max_dist_m"]))
        gen = torch.Generator(device=hand.device)
        gen.manual_seed(derive_seed(seed, "grasp_opt", hand.name, chunk[0].object_id, start) % (2**63))
        t0 = time.perf_counter()
        res = optimise(energy, x0["root_pos_world"], x0["root_rot6d"], x0["q"], x0["contact_ids"], anneal, gen,
                       log_every=max(1, anneal.steps // 10))
        summary["seconds_optimise"] += time.perf_counter() - t0
        summary["accept_rate"].append(res.accept_rate)
        summary["started"] += len(obj_index)
        summary["non_finite"] += int((~res.valid).sum())
        cols["item"].append(np.repeat(np.arange(start, start + len(chunk)), n_per))
        cols["root_pos"].append(res.root_pos_world.cpu().numpy())
        cols["root_rot"].append(rot6d_to_matrix(res.root_rot6d).detach().cpu().numpy())
        cols["q"].append(res.q.cpu().numpy())
        cols["contacts"].append(res.contact_ids.cpu().numpy())
        cols["valid"].append(res.valid.cpu().numpy())
        for k in (*TERMS, "energy"):
            cols[k].append(res.terms[k].cpu().numpy())
    out = {k: np.concatenate(v) for k, v in cols.items() if v}
    summary["accept_rate"] = float(np.mean(summary["accept_rate"])) if summary["accept_rate"] else 0.0
    return out, summary


def object_rows(object_dirs: list[str | Path], workdir: str | Path, scales_m: list[float]) -> list[dict[str, Any]]:
    """What the metrics need of each accepted object of a shard, read from its step folders
    (so a shard depends on its own objects only, not on the whole objects index)."""
    from dexdata.objects.repair import mass_properties

    rows = []
    for d in map(Path, object_dirs):
        prep = folders.read_status(d / "prepared", "prepared")
        if prep["status"] != "ok":
            continue
        mesh = folders.load_unit_mesh(d / "prepared")
        root = Path(workdir).resolve()
        for s in scales_m:
            com = np.asarray(mass_properties(mesh, float(s), 1000.0)["center_of_mass"], dtype=float)
            rows.append({
                "object_id": prep["object_id"], "scale_m": float(s),
                "points_path": str((d / "points" / folders.POINTS_FILE).resolve().relative_to(root)),
                "coacd_dir": str((d / "coacd").resolve().relative_to(root)),
                "center_of_mass_obj": com.tolist(),
            })
    return rows


def append_grasp_row(cols: dict[str, list], it: Item, scene: str, hand_name: str, grasp_id: int,
                     res: dict[str, np.ndarray], i: int, root_rot: np.ndarray) -> None:
    """Append grasp ``i`` of an optimiser result (``res``: root_pos, q, contacts and every term, as
    :func:`optimise_items` returns) on item ``it`` to the grasp-table columns ``cols``;
    ``root_rot`` (3, 3) is its root rotation matrix."""
    cols["object_id"].append(it.object_id)
    cols["scale_m"].append(float(it.scale_m))
    cols["pose_id"].append(int(it.pose_id))
    cols["scene"].append(scene)
    cols["hand"].append(hand_name)
    cols["grasp_id"].append(int(grasp_id))
    cols["object_pos_world_m"].append(np.asarray(it.object_pos_world, float).tolist())
    cols["object_quat_wxyz_world"].append(np.asarray(it.object_quat_wxyz_world, float).tolist())
    cols["root_pos_world_m"].append(res["root_pos"][i].astype(float).tolist())
    cols["root_quat_wxyz_world"].append(matrix_to_quat_wxyz(np.asarray(root_rot, float)[None])[0].tolist())
    cols["joint_pos_rad"].append(res["q"][i].astype(np.float32).tolist())
    cols["contact_ids"].append(res["contacts"][i].astype(np.int32).tolist())
    for k in (*TERMS, "energy"):
        cols[k].append(float(res[k][i]))


def grasp_table(hand_name: str, joint_names: list[str], items: list[Item], res: dict[str, np.ndarray],
                keep: dict[str, float], scene: str, n_per: int) -> pa.Table:
    """The kept grasps of :func:`optimise_items`' result as a grasp table (no metric columns)."""
    if items:
        terms = {k: torch.as_tensor(res[k]) for k in (*TERMS, "energy")}
        mask = (_keep_mask(terms, keep) & torch.as_tensor(res["valid"])).numpy()
    else:
        mask = np.zeros(0, dtype=bool)
    rows: dict[str, list] = {f.name: [] for f in grasp_schema.GRASP_FIELDS}
    for i in np.flatnonzero(mask):
        append_grasp_row(rows, items[res["item"][i]], scene, hand_name, int(i % n_per), res, i, res["root_rot"][i])
    return pa.Table.from_pydict(rows, schema=grasp_schema.grasp_schema({hand_name: joint_names}))


def run_seed_shard(hand_dir: str | Path, object_dirs: list[str | Path], cfg: dict[str, Any], seed: int,
                   device: str, out_path: str | Path, workdir: str | Path, summary_path: str | Path | None = None,
                   evaluate: bool = True, sim_cfg: dict[str, Any] | None = None,
                   backend: str = "sapien") -> dict[str, Any]:
    """Seed grasps of one hand for one shard of objects, written to ``out_path`` (Parquet);
    ``backend``: the physics backend of the grasp test (:func:`dexdata.physics.available_backends`)."""
    scene = cfg["scene"]
    hand = HandGeometry.load(hand_dir, device)
    items = shard_items([Path(d) for d in object_dirs], list(cfg["scales"]), scene, int(cfg["poses_per_scale"]))
    n_per = int(cfg["grasps_per_item"])
    if items:
        res, summary = optimise_items(hand, items, cfg, seed, scene)
    else:
        res, summary = {}, {"items": 0, "started": 0, "non_finite": 0, "seconds_optimise": 0.0, "accept_rate": 0.0}
    if summary["non_finite"]:
        log.warning("%s: dropped %d of %d grasps that became non-finite", hand.name, summary["non_finite"],
                    summary["started"])
    table = grasp_table(hand.name, hand.joint_names, items, res, cfg["keep"], scene, n_per)
    metric_summary: dict[str, Any] = {}
    if evaluate and not table.num_rows:
        from dexdata.metrics.evaluate import METRIC_FIELDS

        for f in METRIC_FIELDS:  # same columns in every shard, even an empty one
            table = table.append_column(f, pa.array([], type=f.type))
    elif evaluate:
        from dexdata.metrics.evaluate import evaluate_grasps, with_metrics

        mcfg = cfg.get("metrics", {})
        per_grasp, metric_summary = evaluate_grasps(
            table, Path(workdir), {"metrics": mcfg, "objects": {"sim": sim_cfg or {}}},
            simulate=bool(mcfg.get("simulate", True)), object_rows=object_rows(object_dirs, workdir, cfg["scales"]),
            backend=backend)
        table = with_metrics(table, per_grasp)
    errors = grasp_schema.validate_table(table, table.schema)
    if errors:
        raise ValueError("; ".join(errors))
    write_parquet(out_path, table)
    summary.update(hand=hand.name, kept=int(table.num_rows), metrics=metric_summary,
                   num_spheres=hand.num_spheres, steps=int(cfg["steps"]), device=str(device))
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s: kept %d of %d grasps (%d items) in %.1f s", hand.name, table.num_rows, summary["started"],
             len(items), summary["seconds_optimise"])
    return summary
