"""The seed stage: seed grasps of one hand for one shard of objects (lift task), and key poses of one
hand on every articulated object (articulation task), each written as one Parquet file with a
summary JSON.

Items are (object, scale, stable pose) for table-top scenes or (object, scale) in free space
(:mod:`dexdata.objects.items`). Every item gets ``grasps_per_item`` starts; all items of the shard
are optimised together (:func:`dexdata.grasp.batch.optimise_items`). Grasps whose state became
non-finite are dropped (counted in the log and the summary); the rest are kept when every threshold
in ``keep`` holds. Kept grasps get the metrics of :mod:`dexdata.metrics` (schema
:mod:`dexdata.seed.schema`).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pyarrow as pa

from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.articulation import ARTI_TERMS, keep_mask, load_articulated_scene, optimise_articulated
from dexdata.grasp.batch import grasp_table, optimise_items
from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz
from dexdata.io import write_json, write_parquet
from dexdata.metrics.grasps import METRIC_FIELDS, evaluate_grasps, with_metrics
from dexdata.objects import folders
from dexdata.objects.items import shard_items, table_mesh
from dexdata.objects.repair import mass_properties
from dexdata.seed.schema import articulation_schema

log = logging.getLogger(__name__)


def object_rows(object_dirs: list[str | Path], workdir: str | Path, scales_m: list[float]) -> list[dict[str, Any]]:
    """What the metrics need of each accepted object of a shard, read from its step folders
    (so a shard depends on its own objects only, not on the whole objects index)."""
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


def run_seed_shard(hand_dir: str | Path, object_dirs: list[str | Path], cfg: dict[str, Any], seed: int,
                   device: str, out_path: str | Path, workdir: str | Path, summary_path: str | Path | None = None,
                   evaluate: bool = True, sim_cfg: dict[str, Any] | None = None,
                   backend: str = "sapien",
                   engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Seed grasps of one hand for one shard of objects, written to ``out_path`` (Parquet);
    ``backend``: the physics backend of the grasp test (:func:`dexdata.physics.available_backends`),
    made with its entry of ``engine_options`` (:func:`dexdata.physics.engine_options`)."""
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

        for f in METRIC_FIELDS:  # same columns in every shard, even an empty one
            table = table.append_column(f, pa.array([], type=f.type))
    elif evaluate:

        mcfg = cfg.get("metrics", {})
        per_grasp, metric_summary = evaluate_grasps(
            table, Path(workdir), {"metrics": mcfg, "objects": {"sim": sim_cfg or {}}},
            simulate=bool(mcfg.get("simulate", True)), object_rows=object_rows(object_dirs, workdir, cfg["scales"]),
            backend=backend, engine_options=engine_options)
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


def run_articulation_seed(hand_dir: str | Path, object_dirs: list[str | Path], cfg: dict[str, Any], seed: int,
                          device: str, out_path: str | Path, summary_path: str | Path | None = None) -> dict:
    """Key poses of one hand on every articulated object; the kept ones to ``out_path``."""
    hand = HandGeometry.load(hand_dir, device)
    schema = articulation_schema({hand.name: hand.joint_names})
    rows: dict[str, list] = {f.name: [] for f in schema}
    summary = {"hand": hand.name, "objects": 0, "started": 0, "kept": 0, "non_finite": 0, "seconds_optimise": 0.0}
    for d in map(Path, object_dirs):
        scene = load_articulated_scene(d)
        res = optimise_articulated(hand, scene, cfg, seed, table_mesh())
        mask = keep_mask(res, cfg.get("keep", {}))
        summary["objects"] += 1
        summary["started"] += len(mask)
        summary["kept"] += int(mask.sum())
        summary["non_finite"] += int((~res["valid"]).sum())
        summary["seconds_optimise"] += res["seconds"]
        inter = scene.interactable
        for i in np.flatnonzero(mask):
            rows["object_id"].append(scene.object_id)
            rows["family"].append(str(scene.meta.get("family") or scene.meta.get("source", "")))
            rows["hand"].append(hand.name)
            rows["grasp_id"].append(int(i))
            rows["joint_type"].append(inter["type"])
            rows["joint_value"].append(float(inter["closed"]))
            rows["root_pos_world_m"].append(res["root_pos"][i].astype(float).tolist())
            rows["root_quat_wxyz_world"].append(matrix_to_quat_wxyz(res["root_rot"][i][None].astype(float))[0].tolist())
            rows["joint_pos_rad"].append(res["q"][i].astype(np.float32).tolist())
            rows["contact_ids"].append(res["contacts"][i].astype(np.int32).tolist())
            for k in (*ARTI_TERMS, "energy"):
                rows[k].append(float(res[k][i]))
        log.info("%s on %s: kept %d of %d", hand.name, scene.object_id, int(mask.sum()), len(mask))
    table = pa.Table.from_pydict(rows, schema=schema)
    write_parquet(out_path, table)
    if summary_path is not None:
        write_json(summary_path, summary)
    return summary
