"""Post-optimisation of sampled key poses: E_post = w_dis E_dis + w_sdf E_sdf + w_j E_j + w_s E_s.

The paper's refinement after sampling (section 3): the seed stage's energy and annealing optimiser
(:mod:`dexdata.grasp.energy`, :mod:`dexdata.grasp.optimizer`) with the force-closure weight at 0, for
100 steps by default, from the sampled poses instead of random starts. Contacts for E_dis start as
the candidates nearest the object in the sampled pose (so the first steps pull the fingers that
are already close, not random ones) and are resampled as in the seed stage.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from dexdata.grasp.energy import TERMS, EnergyWeights, GraspEnergy
from dexdata.grasp.hand import HandGeometry
from dexdata.grasp.hand import rot6d_to_matrix
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.kernels.contact import surface_contact
from dexdata.kernels.meshes import MeshBank
from dexdata.objects.items import Item, table_mesh
from dexdata.seeding import derive_seed


def nearest_contacts(hand: HandGeometry, energy: GraspEnergy, root_pos: torch.Tensor, rot6d: torch.Tensor,
                     q: torch.Tensor, num_contacts: int) -> torch.Tensor:
    """(B, n) the n contact candidates with the smallest distance to the object."""
    with torch.no_grad():
        ids = torch.arange(hand.num_contacts, device=hand.device).expand(len(q), -1)
        link_pos, link_rot = hand.links(root_pos, rot6d_to_matrix(rot6d), q)
        points, _ = hand.contacts_world(link_pos, link_rot, ids)
        d, _, _ = surface_contact(points, energy.bank, energy.object_index, energy.max_dist_m)
    return torch.topk(d.abs(), min(num_contacts, hand.num_contacts), dim=1, largest=False).indices


def post_optimise(hand: HandGeometry, items: list[Item], item_index: np.ndarray, root_pos_world: np.ndarray,
                  root_rot6d: np.ndarray, q: np.ndarray, cfg: dict[str, Any], seed: int, scene: str,
                  tag: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Refine B sampled poses (``item_index`` (B,) into ``items``); per-pose columns and a summary.

    ``cfg``: ``steps``, ``batch_size``, ``weights`` (E_post's; ``fc`` is forced to 0),
    ``annealing`` (AnnealingParams keys), ``num_contacts``, ``max_dist_m``."""
    anneal = AnnealingParams.from_config({**cfg.get("annealing", {}), "steps": int(cfg["steps"])})
    weights = EnergyWeights.from_config({**cfg.get("weights", {}), "fc": 0.0})
    n_contacts = int(cfg.get("num_contacts", 4))
    dev = hand.device
    order = np.argsort(item_index, kind="stable")
    cols: dict[str, list] = {k: [] for k in ("row", "root_pos", "root_rot6d", "q", "contacts", "valid", *TERMS,
                                             "energy")}
    summary = {"poses": int(len(item_index)), "non_finite": 0, "seconds": 0.0}
    batch = max(1, int(cfg["batch_size"]))
    start = 0
    while start < len(order):
        rows = order[start:start + batch]
        start += len(rows)
        chunk_items = sorted(set(item_index[rows].tolist()))
        local = {k: i for i, k in enumerate(chunk_items)}
        meshes = [items[k].mesh_world for k in chunk_items] + ([table_mesh()] if scene == "table" else [])
        bank = MeshBank.from_trimesh(meshes, dev)
        obj = torch.as_tensor([local[k] for k in item_index[rows]], device=dev, dtype=torch.int32)
        scene_idx = torch.arange(len(chunk_items), len(meshes), device=dev, dtype=torch.int32)
        origin = torch.as_tensor(np.stack([items[k].object_pos_world for k in item_index[rows]]), device=dev,
                                 dtype=torch.float32)
        energy = GraspEnergy(hand, bank, obj, scene_idx, origin, weights, float(cfg.get("max_dist_m", 1.0)))
        f32 = dict(device=dev, dtype=torch.float32)
        x_pos = torch.as_tensor(root_pos_world[rows], **f32)
        x_rot = torch.as_tensor(root_rot6d[rows], **f32)
        x_q = torch.as_tensor(q[rows], **f32)
        ids = nearest_contacts(hand, energy, x_pos, x_rot, x_q, n_contacts)
        gen = torch.Generator(device=dev).manual_seed(derive_seed(seed, "post_opt", hand.name, tag, start) % (2**63))
        t0 = time.perf_counter()
        res = optimise(energy, x_pos, x_rot, x_q, ids, anneal, gen, log_every=max(1, anneal.steps // 5))
        summary["seconds"] += time.perf_counter() - t0
        summary["non_finite"] += int((~res.valid).sum())
        cols["row"].append(rows)
        cols["root_pos"].append(res.root_pos_world.cpu().numpy())
        cols["root_rot6d"].append(res.root_rot6d.detach().cpu().numpy())
        cols["q"].append(res.q.cpu().numpy())
        cols["contacts"].append(res.contact_ids.cpu().numpy())
        cols["valid"].append(res.valid.cpu().numpy())
        for k in (*TERMS, "energy"):
            cols[k].append(res.terms[k].cpu().numpy())
    if not cols["row"]:
        return {}, summary
    out = {k: np.concatenate(v) for k, v in cols.items()}
    inverse = np.argsort(out.pop("row"))
    return {k: v[inverse] for k, v in out.items()}, summary
