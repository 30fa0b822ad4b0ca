"""Grasp synthesis of a batch of scene items: every item (:mod:`dexdata.objects.items`) gets
``grasps_per_item`` starts (:mod:`dexdata.grasp.init`); items are optimised together in batches of
at most ``batch_size`` grasps (:mod:`dexdata.grasp.optimizer`) against their scene meshes; the
kept grasps (valid, every ``keep`` threshold met: :func:`within_limits`) become grasp-table rows
(:mod:`dexdata.grasp.schema`). The seed stage, generation and evaluation build on it.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import pyarrow as pa
import torch

from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.energy import TERMS, EnergyWeights, GraspEnergy
from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz, rot6d_to_matrix
from dexdata.grasp.init import InitParams, initial_poses
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.kernels.meshes import MeshBank
from dexdata.objects.items import Item, table_mesh
from dexdata.seeding import derive_seed, make_rng

log = logging.getLogger(__name__)


def within_limits(terms: dict[str, torch.Tensor], keep: dict[str, float], section: str = "grasp.keep") -> torch.Tensor:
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
        mask = (within_limits(terms, keep) & torch.as_tensor(res["valid"])).numpy()
    else:
        mask = np.zeros(0, dtype=bool)
    rows: dict[str, list] = {f.name: [] for f in grasp_schema.GRASP_FIELDS}
    for i in np.flatnonzero(mask):
        append_grasp_row(rows, items[res["item"][i]], scene, hand_name, int(i % n_per), res, i, res["root_rot"][i])
    return pa.Table.from_pydict(rows, schema=grasp_schema.grasp_schema({hand_name: joint_names}))


