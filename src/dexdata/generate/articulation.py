"""Rounds of the articulation task (rules/generate.smk, docs/generate.md "Articulation rounds").

A round's articulation dataset is three tables of the same demonstrations, in the articulation
stage's layouts, so the trajectory planner, the simulator and the release read them as they read
the seed stage's (``generate/articulation/<hand>/round-<r>/``):

- ``keys.parquet``: the key poses (:func:`dexdata.seed.schema.articulation_schema`) with ``round``,
  ``source`` and ``point_index`` (the associated point: a row of the object's
  :class:`~dexdata.grasp.articulation.ArticulatedCloud` on the moving part);
- ``trajectories.parquet``: their opening trajectories (:mod:`dexdata.motion.schema`);
- ``simulate.parquet``: their simulator labels, every one a success.

- :func:`seed_round`: round 0 = the seed key poses whose opening the simulator accepted.
- :func:`train_round`: DexSimple (:mod:`dexdata.model`, the lift's code) on round r-1 in each
  object's handle frame: the PointNet reads the cloud with a part label channel, the conditions
  add the joint type and the target direction (``task``) to the associated point; the SDF loss
  sees part and base, the contact distance the moving part.
- :func:`propose_round`: the hand's budget (:func:`num_proposals`: pi x |round r-1| between
  ``min_proposals`` and ``max_proposals``), debiased conditions on the handle region
  (:mod:`dexdata.debias.articulated`) -> samples (in each object's :func:`handle_frame`) -> E_post
  with the task wrench term (the seed's E_arti, ``generate.post_opt``'s steps, weights and
  annealing), joints projected onto the limits -> ``articulation.keep``; a key-pose table for
  ``motion articulation``.
- :func:`merge_round`: round r = round r-1 + the successes, at most ``max_per_object`` rows per object.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import Counter
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import torch

from dexdata.debias.articulated import ArticulationDebiasParams, articulation_conditions, associate_articulated
from dexdata.debias.associate import HandHeading, quat_wxyz_to_matrix
from dexdata.errors import ConfigError
from dexdata.generate import schema as gen_schema
from dexdata.generate.postopt import nearest_contacts
from dexdata.generate.rebalance import capped
from dexdata.grasp.articulation import (
    ARTI_TERMS, ArticulatedCloud, ArticulatedScene, articulated_cloud, articulated_energy, keep_mask,
    load_articulated_scene, task_condition,
)
from dexdata.grasp.energy import EnergyWeights
from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz, rot6d_to_matrix
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.io import read_parquet, write_json, write_parquet
from dexdata.metrics.entropy import entropy_summary
from dexdata.model.cvae import Conditions, DexSimple, ModelSpec
from dexdata.model.data import articulation_pose_set
from dexdata.model.pose import PoseCodec
from dexdata.model.train import (
    config_hash, load_checkpoint, save_checkpoint, save_untrained, train_dexsimple, TrainParams, write_curves,
)
from dexdata.objects.items import table_mesh
from dexdata.seed.schema import articulation_schema
from dexdata.seeding import derive_seed, make_rng

log = logging.getLogger(__name__)

KEYS = ("object_id", "hand", "grasp_id")
ROUND_FIELDS = [f for f in gen_schema.SOURCE_FIELDS if f.name in ("round", "source", "point_index")]
PROPOSAL_FIELD = pa.field("proposal_id", pa.int64())


def keys_schema(hand: str, joint_names: list[str], proposals: bool = False) -> pa.Schema:
    """A round's key-pose table: the articulation seed layout + round, source, point_index
    (+ proposal_id in a round's proposal table)."""
    base = articulation_schema({hand: list(joint_names)})
    fields = list(base) + ROUND_FIELDS + ([PROPOSAL_FIELD] if proposals else [])
    return pa.schema(fields, metadata={**base.metadata, b"dexdata.schema": b"articulation_round_keys"})


def _read(path: str | Path, what: str) -> pa.Table:
    return read_parquet(path, f"{what} is missing")


def _key(row: dict) -> tuple:
    return tuple(row[k] for k in KEYS)


HANDLE_FRAME = "handle"  # the frame DexSimple's articulation poses and clouds are in (checkpoint provenance)


def handle_frame(interactable: dict) -> tuple[np.ndarray, np.ndarray]:
    """The handle frame of an articulated object: (origin_obj_m (3,), rot_obj_handle (3, 3)), the
    columns its axes in the object frame. Origin at the handle point; z along the pull direction
    (``handle_pull_dir_obj``); x the world up axis made orthogonal to z (world x when the pull is
    within 25 degrees of vertical); y = z x x. A pose learnt on one object's handle transfers to
    another's: the frame is where the hand must be, whatever the object's size and layout."""
    origin = np.asarray(interactable["handle_pos_obj_m"], float)
    z = np.asarray(interactable["handle_pull_dir_obj"], float)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = helper - (helper @ z) * z
    x = x / np.linalg.norm(x)
    return origin, np.stack([x, np.cross(z, x), z], axis=1)


def cloud_in_frame(cloud: ArticulatedCloud, origin: np.ndarray, rot: np.ndarray) -> ArticulatedCloud:
    """``cloud`` (object frame) in the frame (``origin``, ``rot``: :func:`handle_frame`); same rows."""
    return ArticulatedCloud((cloud.points_obj_m - origin) @ rot, cloud.normals_obj @ rot, cloud.on_part)


def keys_in_frame(table: pa.Table, frames: dict[str, tuple[np.ndarray, np.ndarray]]) -> pa.Table:
    """A key-pose table with the root poses moved from the object (= world) frame to each row's
    object's handle frame (what DexSimple trains on); the other columns unchanged."""
    n = table.num_rows
    pos = np.asarray(table.column("root_pos_world_m").to_pylist(), float).reshape(n, 3)
    rot = quat_wxyz_to_matrix(np.asarray(table.column("root_quat_wxyz_world").to_pylist(), float).reshape(n, 4))
    for i, oid in enumerate(table.column("object_id").to_pylist()):
        origin, r = frames[oid]
        pos[i], rot[i] = r.T @ (pos[i] - origin), r.T @ rot[i]
    quat = matrix_to_quat_wxyz(rot) if n else np.zeros((0, 4))
    for name, value in (("root_pos_world_m", pos), ("root_quat_wxyz_world", quat)):
        i = table.schema.get_field_index(name)
        table = table.set_column(i, table.schema.field(i), pa.array(value.tolist(), table.schema.field(i).type))
    return table


class ArticulatedObjects:
    """The articulated objects of a round: scenes, clouds (object frame = world frame) and task
    conditions, by object id; ``frames`` and ``network_clouds``: each object's handle frame and
    its cloud in it (DexSimple's input)."""

    def __init__(self, object_dirs: Sequence[str | Path], num_points: int, seed: int):
        self.scenes: dict[str, ArticulatedScene] = {}
        self.clouds: dict[str, ArticulatedCloud] = {}
        for d in sorted(map(Path, object_dirs)):
            scene = load_articulated_scene(d)
            self.scenes[scene.object_id] = scene
            self.clouds[scene.object_id] = articulated_cloud(scene, int(num_points), seed)
        self.tasks = {o: task_condition(s.interactable) for o, s in self.scenes.items()}
        self.frames = {o: handle_frame(s.interactable) for o, s in self.scenes.items()}
        self.network_clouds = {o: cloud_in_frame(c, *self.frames[o]) for o, c in self.clouds.items()}

    @property
    def interactables(self) -> dict[str, dict]:
        return {o: s.interactable for o, s in self.scenes.items()}


def _filtered(table: pa.Table, keep: set[tuple]) -> pa.Table:
    rows = [_key(r) in keep for r in table.select(list(KEYS)).to_pylist()]
    return table.filter(pa.array(rows, pa.bool_()))


def _write_round(keys: pa.Table, trajs: pa.Table, sims: pa.Table, out: Sequence[str | Path]) -> None:
    for table, path in zip((keys, trajs, sims), out):
        write_parquet(path, table)


def _successes(sim: pa.Table) -> set[tuple]:
    return {_key(r) for r in sim.select([*KEYS, "success"]).to_pylist() if r["success"]}


def seed_round(hand_dir: str | Path, seed_path: str | Path, traj_path: str | Path, sim_path: str | Path,
               object_dirs: Sequence[str | Path], num_points: int, seed: int, out: Sequence[str | Path],
               summary_path: str | Path | None = None) -> dict[str, Any]:
    """Round 0 of one hand: the seed key poses whose opening the simulator accepted (``out``: the
    keys, trajectories and labels paths)."""
    hand = HandHeading.load(hand_dir)
    keys, trajs, sims = (_read(seed_path, "articulation key poses"), _read(traj_path, "articulation trajectories"),
                         _read(sim_path, "articulation labels"))
    ok = _successes(sims)
    rows = [r for r in keys.to_pylist() if _key(r) in ok]
    missing = ok - {_key(r) for r in rows}
    if missing:
        raise ValueError(f"{sim_path}: labelled demonstrations {sorted(missing)[:3]} have no key pose in {seed_path}")
    schema = keys_schema(hand.name, hand.joint_names)
    base = pa.Table.from_pylist([{f.name: r[f.name] for f in articulation_schema({})} for r in rows],
                                schema=articulation_schema({hand.name: hand.joint_names}))
    objects = ArticulatedObjects(object_dirs, num_points, seed)
    points = associate_articulated(base, objects.clouds, hand, str(seed_path))
    for r, p in zip(rows, points):
        r.update(round=0, source="seed", point_index=int(p))
    table = pa.Table.from_pylist(rows, schema=schema)
    _write_round(table, _filtered(trajs, ok), _filtered(sims, ok), out)
    summary = {"task": "articulation", "hand": hand.name, "round": 0, "size": table.num_rows, "new": table.num_rows,
               "rollouts": sims.num_rows, "success_rate": table.num_rows / max(1, sims.num_rows)}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s articulation round 0: %d seed demonstrations of %d rollouts", hand.name, table.num_rows,
             sims.num_rows)
    return summary


# -- training ------------------------------------------------------------------------------------
def model_spec(hand: HandGeometry, model_cfg: dict[str, Any], num_points: int) -> ModelSpec:
    """The lift's ``generate.model`` shape with a 4-channel PointNet input (the part label) and the
    ``task`` condition added to its conditions."""
    cfg = dict(model_cfg)
    layers = list(cfg.get("pointnet_layers", (3, 64, 128, 1024, 256)))
    conditions = tuple(cfg.get("conditions", ("point",)))
    return ModelSpec(pose_dim=9 + hand.num_dof, num_frames=1, pointnet_layers=(4, *layers[1:]),
                     cvae_layers=tuple(cfg.get("cvae_layers", (256, 512, 256))),
                     latent_dim=int(cfg.get("latent_dim", 256)),
                     conditions=conditions + (() if "task" in conditions else ("task",)),
                     num_points=int(num_points), global_points=min(int(num_points), int(cfg.get("global_points", 1024))))


def train_round(hand_dir: str | Path, keys_path: str | Path, object_dirs: Sequence[str | Path],
                model_cfg: dict[str, Any], train_cfg: dict[str, Any], num_points: int, seed: int, round_index: int,
                device: str, out_checkpoint: str | Path, curves_csv: str | Path, curves_png: str | Path
                ) -> dict[str, Any]:
    """DexSimple on one hand's articulation round r-1, its poses and clouds in each object's
    :func:`handle_frame`; an empty round writes an untrained checkpoint (the hand proposes nothing
    this round), as the lift does."""
    hand = HandGeometry.load(hand_dir, device)
    table = _read(keys_path, "articulation round key poses")
    title = f"DexSimple articulation {hand.name}, round {round_index}"
    if not table.num_rows:
        log.warning("%s articulation round %d: %s is empty, no success to train on: this hand proposes nothing "
                    "this round", hand.name, round_index, keys_path)
        provenance = {"task": "articulation", "round": int(round_index), "dataset": str(keys_path),
                      "dataset_rows": 0, "seed": int(seed)}
        save_untrained(out_checkpoint, hand, provenance)
        write_curves([], curves_csv, curves_png, f"{title}: no training data")
        return provenance
    objects = ArticulatedObjects(object_dirs, num_points, seed)
    codec = PoseCodec(hand.lower, hand.upper, float(model_cfg.get("pos_scale_m", 0.05)))
    data = articulation_pose_set(keys_in_frame(table, objects.frames), objects.network_clouds, objects.tasks, codec,
                                 hand.device, np.asarray(table.column("point_index").to_pylist()), str(keys_path))
    params = TrainParams.from_config(train_cfg)
    torch.manual_seed(derive_seed(seed, "dexsimple_arti_init", hand.name, round_index) % (2**63))
    model = DexSimple(model_spec(hand, model_cfg, num_points)).to(hand.device)
    t0 = time.perf_counter()
    history = train_dexsimple(model, hand, codec, data, params,
                              derive_seed(seed, "dexsimple_arti_train", hand.name, round_index))
    provenance = {"task": "articulation", "round": int(round_index), "dataset": str(keys_path),
                  "dataset_rows": table.num_rows, "data_sha256": data.digest(),
                  "model_config_sha256": config_hash(model_cfg), "train_config_sha256": config_hash(train_cfg),
                  "frame": HANDLE_FRAME,
                  "seed": int(seed), "device": str(device), "seconds": time.perf_counter() - t0}
    save_checkpoint(out_checkpoint, model, hand, codec, params, history, provenance)
    write_curves(history, curves_csv, curves_png, f"{title}: {table.num_rows} poses, {params.steps} steps")
    log.info("%s articulation round %d: trained on %d poses in %.1f s", hand.name, round_index, table.num_rows,
             provenance["seconds"])
    return provenance


# -- proposals -----------------------------------------------------------------------------------
def num_proposals(dataset_size: int, scaling_ratio: float, max_proposals: int | None,
                  min_proposals: int = 0) -> int:
    """The proposal budget of one hand and round: pi x |round r-1|, raised to ``min_proposals``
    (a hand with few successes still gets that many: pi x 1 = 10 proposals are too few to find a
    second success, docs/generate.md), then capped at ``max_proposals`` (None: no cap; the cap
    wins over the floor: a config that lowers only the cap gets the cap, one that sets the floor
    above the cap is refused by the config check). A hand with an empty round r-1 gets none (its
    checkpoint is untrained)."""
    if isinstance(min_proposals, bool) or int(min_proposals) != min_proposals or int(min_proposals) < 0:
        raise ConfigError(f"generate.articulation.min_proposals: expected an integer >= 0, got {min_proposals!r}")
    if dataset_size <= 0:
        return 0
    n = max(int(math.ceil(float(scaling_ratio) * dataset_size)), int(min_proposals))
    return min(n, int(max_proposals)) if max_proposals is not None else n


def sample_key_poses(model: DexSimple, codec: PoseCodec, hand: HandGeometry, objects: ArticulatedObjects,
                     conditions: list[dict], generator: torch.Generator) -> dict[str, np.ndarray]:
    """One decoded pose per condition row, sampled in the object's handle frame (the network's
    clouds) and returned in the object frame = world frame: root position, 6D rotation, joints
    clipped to the limits."""
    if not conditions:
        return {"root_pos": np.zeros((0, 3)), "root_rot6d": np.zeros((0, 6)), "q": np.zeros((0, hand.num_dof))}
    ids = sorted(objects.clouds)
    index = {o: i for i, o in enumerate(ids)}
    f32 = dict(device=hand.device, dtype=torch.float32)
    points = torch.as_tensor(np.stack([objects.network_clouds[o].features() for o in ids]), **f32)
    tasks = torch.as_tensor(np.stack([objects.tasks[o] for o in ids]), **f32)
    obj = torch.as_tensor([index[r["object_id"]] for r in conditions], device=hand.device)
    pidx = torch.as_tensor([r["point_index"] for r in conditions], device=hand.device)
    x = model.sample(points, Conditions(obj_index=obj, point_index=pidx, task=tasks[obj]), generator=generator)
    pos, rot, q = codec.decode(x[:, 0])
    origin = np.stack([objects.frames[r["object_id"]][0] for r in conditions])  # (B, 3)
    frame = np.stack([objects.frames[r["object_id"]][1] for r in conditions])  # (B, 3, 3)
    pos_obj = origin + np.einsum("bij,bj->bi", frame, pos.cpu().numpy().astype(float))
    rot_obj = frame @ rot.cpu().numpy().astype(float)
    return {"root_pos": pos_obj, "root_rot6d": np.concatenate([rot_obj[:, :, 0], rot_obj[:, :, 1]], -1),
            "q": torch.minimum(torch.maximum(q, hand.lower), hand.upper).cpu().numpy()}


def post_optimise(hand: HandGeometry, scene: ArticulatedScene, sampled: dict[str, np.ndarray], rows: np.ndarray,
                  arti_cfg: dict[str, Any], post_cfg: dict[str, Any], seed: int, tag: str) -> dict[str, np.ndarray]:
    """E_post of one object's sampled poses (``rows`` of ``sampled``): the seed's E_arti with the
    task wrench term at the articulation weight, ``post_cfg``'s weights for the others, its steps
    and annealing; contacts start at the candidates nearest the moving part. The result's joints
    are projected onto the limits and its terms measured at the projected pose (``projected``:
    (n,) the poses whose joints moved)."""
    n = len(rows)
    weights = {**post_cfg.get("weights", {}), "fc": float(arti_cfg.get("weights", {}).get("fc", 1.0))}
    energy = articulated_energy(hand, scene, n, EnergyWeights.from_config(weights), arti_cfg, seed, table_mesh())
    f32 = dict(device=hand.device, dtype=torch.float32)
    pos, rot6d, q = (torch.as_tensor(sampled[k][rows], **f32) for k in ("root_pos", "root_rot6d", "q"))
    ids = nearest_contacts(hand, energy, pos, rot6d, q, int(post_cfg.get("num_contacts", 4)))
    anneal = AnnealingParams.from_config({**post_cfg.get("annealing", {}), "steps": int(post_cfg["steps"])})
    gen = torch.Generator(device=hand.device).manual_seed(derive_seed(seed, "arti_post_opt", hand.name, tag,
                                                                      scene.object_id) % (2**63))
    res = optimise(energy, pos, rot6d, q, ids, anneal, gen, log_every=max(1, anneal.steps // 5))
    # the annealing steps leave joints past their limits (E_joint is a soft term); the planner and
    # the simulator's drives cannot command them, so the key pose is projected onto the limits and
    # every term is measured again at the projected pose (what articulation.keep judges)
    q_limits = torch.minimum(torch.maximum(res.q, hand.lower), hand.upper)
    projected = (q_limits != res.q).any(1)
    with torch.no_grad():
        terms = energy.terms(res.root_pos_world, res.root_rot6d, q_limits, res.contact_ids)
    valid = res.valid & torch.isfinite(terms["energy"])
    out = {"root_pos": res.root_pos_world.cpu().numpy(),
           "root_rot": rot6d_to_matrix(res.root_rot6d).detach().cpu().numpy(), "q": q_limits.cpu().numpy(),
           "contacts": res.contact_ids.cpu().numpy(), "valid": valid.cpu().numpy(),
           "projected": projected.cpu().numpy()}
    out.update({k: terms[k].detach().cpu().numpy() for k in (*ARTI_TERMS, "energy")})
    return out


def rejections(res: dict[str, np.ndarray], keep: dict[str, float]) -> Counter:
    """Why post-optimised poses are not kept: per ``max_<term>`` of ``keep``, the poses over it
    (a pose over several counts under each), and ``non_finite``."""
    out: Counter = Counter()
    valid = np.asarray(res["valid"], bool)
    out["non_finite"] += int((~valid).sum())
    for key, limit in keep.items():
        term = key.removeprefix("max_")
        if term in res:
            out[key] += int((valid & (np.asarray(res[term]) > float(limit))).sum())
    return out


def propose_round(hand_dir: str | Path, checkpoint: str | Path, keys_path: str | Path,
                  object_dirs: Sequence[str | Path], arti_cfg: dict[str, Any], gen_cfg: dict[str, Any], seed: int,
                  round_index: int, device: str, out_path: str | Path,
                  summary_path: str | Path | None = None) -> dict[str, Any]:
    """Articulation proposals of round r for one hand, kept by ``arti_cfg['keep']``; a key-pose
    table (:func:`keys_schema` with ``proposal_id``). ``gen_cfg``: ``scaling_ratio``,
    ``post_opt``, ``debias`` and the ``articulation`` block (``max_proposals``, ``num_points``,
    ``handle_radius_m``)."""
    hand = HandGeometry.load(hand_dir, device)
    dataset = _read(keys_path, "articulation round key poses")
    ckpt = load_checkpoint(checkpoint, hand)
    frame = ckpt.meta.get("provenance", {}).get("frame")
    if ckpt.model is not None and frame != HANDLE_FRAME:
        raise ValueError(f"{checkpoint}: an articulation checkpoint trained in the {frame or 'object'} frame, not the "
                         f"{HANDLE_FRAME} frame this code samples in (made before the handle frame): retrain it")
    block = gen_cfg["articulation"]
    n = num_proposals(dataset.num_rows, gen_cfg["scaling_ratio"], block.get("max_proposals"),
                      block.get("min_proposals", 0)) if ckpt.model is not None else 0
    objects = ArticulatedObjects(object_dirs, int(block["num_points"]), seed)
    stored: dict[str, list[int]] = {}
    for o, p in zip(dataset.column("object_id").to_pylist(), dataset.column("point_index").to_pylist()):
        stored.setdefault(o, []).append(int(p))
    params = ArticulationDebiasParams.from_config(gen_cfg.get("debias", {}), block.get("handle_radius_m", 0.06))
    conditions = articulation_conditions({o: np.asarray(v) for o, v in stored.items()}, objects.clouds,
                                         objects.interactables, n, make_rng(seed, "debias_arti", hand.name, round_index),
                                         params)
    t0 = time.perf_counter()
    gen = torch.Generator(device=hand.device).manual_seed(
        derive_seed(seed, "dexsimple_arti_sample", hand.name, round_index) % (2**63))
    sampled = sample_key_poses(ckpt.model, ckpt.codec, hand, objects, conditions, gen) if conditions else None
    schema = keys_schema(hand.name, hand.joint_names, proposals=True)
    cols: dict[str, list] = {f.name: [] for f in schema}
    non_finite = projected = 0
    rejected = Counter(dict.fromkeys(("non_finite", *arti_cfg.get("keep", {})), 0))  # every filter, 0s too
    by_object: dict[str, list[int]] = {}
    for i, c in enumerate(conditions):
        by_object.setdefault(c["object_id"], []).append(i)
    for oid, rows in sorted(by_object.items()):
        scene = objects.scenes[oid]
        res = post_optimise(hand, scene, sampled, np.asarray(rows), arti_cfg, gen_cfg["post_opt"], seed,
                            f"round{round_index}")
        non_finite += int((~res["valid"]).sum())
        projected += int(res["projected"].sum())
        rejected.update(rejections(res, arti_cfg.get("keep", {})))
        mask = keep_mask(res, arti_cfg.get("keep", {}))
        for k, i in enumerate(np.flatnonzero(mask)):
            c = conditions[rows[i]]
            cols["object_id"].append(oid)
            cols["family"].append(str(scene.meta.get("family") or scene.meta.get("source", "")))
            cols["hand"].append(hand.name)
            cols["grasp_id"].append(round_index * gen_schema.GRASP_ID_STRIDE + k)
            cols["joint_type"].append(scene.interactable["type"])
            cols["joint_value"].append(float(scene.interactable["closed"]))
            cols["root_pos_world_m"].append(res["root_pos"][i].astype(float).tolist())
            cols["root_quat_wxyz_world"].append(matrix_to_quat_wxyz(res["root_rot"][i][None].astype(float))[0].tolist())
            cols["joint_pos_rad"].append(res["q"][i].astype(np.float32).tolist())
            cols["contact_ids"].append(res["contacts"][i].astype(np.int32).tolist())
            for term in (*ARTI_TERMS, "energy"):
                cols[term].append(float(res[term][i]))
            cols["round"].append(int(round_index))
            cols["source"].append("generated")
            cols["point_index"].append(int(c["point_index"]))
            cols["proposal_id"].append(int(c["proposal_id"]))
    table = pa.Table.from_pydict(cols, schema=schema)
    write_parquet(out_path, table)
    summary = {"task": "articulation", "hand": hand.name, "round": int(round_index), "dataset_size": dataset.num_rows,
               "proposals": n, "kept": table.num_rows, "non_finite": non_finite,
               "joints_projected": projected, "rejected_by": dict(sorted(rejected.items())),
               "proposals_per_object": dict(sorted(Counter(c["object_id"] for c in conditions).items())),
               "seconds": time.perf_counter() - t0, "objects_with_proposals": len(by_object)}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s articulation round %d: %d proposals, %d kept (over articulation.keep: %s; joints projected onto "
             "the limits: %d)", hand.name, round_index, n, table.num_rows, summary["rejected_by"], projected)
    return summary


# -- merge ---------------------------------------------------------------------------------------
def cap_per_object(new_rows: list[dict], previous: pa.Table, max_per_object: int | None,
                   rng: np.random.Generator) -> list[dict]:
    """New successes with every object capped at ``max_per_object`` rows in total; earlier rows are
    never dropped, an object over the cap keeps a seeded random subset of its new rows."""
    return capped(new_rows, previous, ("object_id",), max_per_object, rng)


def merge_round(hand_dir: str | Path, previous: Sequence[str | Path], proposals_path: str | Path,
                traj_path: str | Path, sim_path: str | Path, object_dirs: Sequence[str | Path], num_points: int,
                max_per_object: int | None, seed: int, round_index: int, out: Sequence[str | Path],
                summary_path: str | Path | None = None) -> dict[str, Any]:
    """Round r = round r-1's three tables + the round's successful proposals (capped per object)."""
    hand = HandHeading.load(hand_dir)
    prev_keys, prev_traj, prev_sim = (_read(previous[0], "previous round key poses"),
                                      _read(previous[1], "previous round trajectories"),
                                      _read(previous[2], "previous round labels"))
    proposals = _read(proposals_path, "articulation proposals")
    trajs, sims = _read(traj_path, "articulation trajectories"), _read(sim_path, "articulation labels")
    if trajs.num_rows != proposals.num_rows:
        raise ValueError(f"{traj_path}: {trajs.num_rows} trajectories for {proposals.num_rows} proposals "
                         f"in {proposals_path} (a table of another round)")
    ok = _successes(sims)
    rows = [r for r in proposals.to_pylist() if _key(r) in ok]
    kept = cap_per_object(rows, prev_keys, max_per_object, make_rng(seed, "rebalance_arti", hand.name, round_index))
    schema = keys_schema(hand.name, hand.joint_names)
    new = pa.Table.from_pylist([{f.name: r[f.name] for f in schema} for r in kept], schema=schema)
    # the associated point of the refined key pose (the column's meaning), as the lift's merge
    objects = ArticulatedObjects(object_dirs, num_points, seed)
    points = associate_articulated(new, objects.clouds, hand, str(proposals_path))
    new = new.set_column(new.schema.get_field_index("point_index"), schema.field("point_index"),
                         pa.array(points.astype(np.int32), pa.int32()))
    keys = pa.concat_tables([prev_keys.cast(schema), new])
    dup = [k for k, c in Counter(map(_key, keys.select(list(KEYS)).to_pylist())).items() if c > 1]
    if dup:
        raise ValueError(f"{out[0]}: duplicate key poses {dup[:3]} (a proposal id collides with round r-1)")
    chosen = {_key(r) for r in kept}
    new_traj, new_sim = _filtered(trajs, chosen), _filtered(sims, chosen)
    _write_round(keys, pa.concat_tables([prev_traj, new_traj.cast(prev_traj.schema)]),
                 pa.concat_tables([prev_sim, new_sim], promote_options="permissive"), out)
    summary = {"task": "articulation", "hand": hand.name, "round": int(round_index), "size": keys.num_rows,
               "previous": prev_keys.num_rows, "new": new.num_rows, "proposals_kept": proposals.num_rows,
               "rollouts": sims.num_rows, "successes": len(rows), "dropped_by_rebalance": len(rows) - len(kept),
               "success_rate": len(rows) / sims.num_rows if sims.num_rows else 0.0,
               "failure_reasons": dict(Counter(sims.column("failure_reason").to_pylist())) if sims.num_rows else {}}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s articulation round %d: %d -> %d demonstrations (%d successes of %d rollouts)", hand.name,
             round_index, prev_keys.num_rows, keys.num_rows, len(rows), sims.num_rows)
    return summary


def summary_rows(keys_paths: Sequence[str | Path], round_summaries: Sequence[str | Path],
                 proposal_summaries: Sequence[str | Path], limits: dict[str, tuple[np.ndarray, np.ndarray]]
                 ) -> list[dict[str, Any]]:
    """The articulation rows of ``generate/summary.csv``: per (hand, round) as the lift's
    (``limits``: hand -> joint lower, upper)."""
    stats: dict[tuple, dict] = {}
    for p in round_summaries:
        s = json.loads(Path(p).read_text())
        stats[(s["hand"], int(s["round"]))] = s
    for p in proposal_summaries:
        s = json.loads(Path(p).read_text())
        stats.setdefault((s["hand"], int(s["round"])), {}).update(proposals=s["proposals"])
    rows = []
    for p in keys_paths:
        t = _read(p, "articulation round key poses")
        hand = Path(p).parent.parent.name
        rnd = int(Path(p).parent.name.removeprefix("round-"))
        lo, hi = limits[hand]
        q = np.asarray(t.column("joint_pos_rad").to_pylist(), float).reshape(t.num_rows, len(lo))
        hm, hs = entropy_summary(q, lo, hi) if t.num_rows else (0.0, 0.0)
        hm100, hs100 = entropy_summary(q, lo, hi, 100) if t.num_rows else (0.0, 0.0)
        s = stats.get((hand, rnd), {})
        rows.append({"task": "articulation", "hand": hand, "round": rnd, "size": t.num_rows,
                     "new": int(s.get("new", t.num_rows)), "proposals": int(s.get("proposals", 0)),
                     "proposals_kept": int(s.get("proposals_kept", 0)), "rollouts": int(s.get("rollouts", 0)),
                     "success_rate": float(s.get("success_rate", 0.0)), "h_mean": float(hm), "h_std": float(hs),
                     "h_mean_100": float(hm100), "h_std_100": float(hs100)})
    return sorted(rows, key=lambda r: (r["hand"], r["round"]))
