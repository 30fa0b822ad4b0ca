"""One function per rule of the generate stage (rules/generate.smk); files in, files out.

- :func:`seed_dataset`: round 0 = the seed grasps whose lift trajectory the simulator accepted.
- :func:`train_round`: DexSimple trained on round r-1's dataset -> checkpoint + curves.
- :func:`propose_round`: debiased conditions -> samples -> post-optimisation -> kept key poses
  (a grasp table, so the trajectory and simulate stages take it as they take seed grasps).
- :func:`merge_round`: round r = round r-1 + the new successes, rebalanced.
- :func:`summarise_rounds`: per round and hand counts, success rates, entropy (JSON + CSV) and the
  debias report figures.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import torch

from dexdata.debias.associate import associate_grasps, HandHeading, point_indices_by_object
from dexdata.debias.conditions import conditions_from_counts, DebiasParams
from dexdata.debias.frequency import point_counts_table
from dexdata.debias.objects import PointClouds, scene_rows
from dexdata.debias.report import write_debias_report
from dexdata.generate import articulation as arti_rounds
from dexdata.generate import schema as gen_schema
from dexdata.generate.postopt import post_optimise
from dexdata.generate.rebalance import capped
from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.batch import append_grasp_row, within_limits
from dexdata.grasp.energy import TERMS
from dexdata.grasp.hand import HandGeometry
from dexdata.grasp.hand import rot6d_to_matrix
from dexdata.hands import folders as hand_folders
from dexdata.hands.kinematics import HandKinematics
from dexdata.io import atomic_path, read_parquet, write_json, write_parquet
from dexdata.metrics.entropy import entropy_summary
from dexdata.model.cvae import Conditions, DexSimple, ModelSpec
from dexdata.model.data import load_points_obj, pose_set, posed_points
from dexdata.model.pose import PoseCodec
from dexdata.model.train import config_hash, load_checkpoint, save_checkpoint, save_untrained, train_dexsimple, TrainParams, write_curves
from dexdata.objects.items import shard_items
from dexdata.seeding import derive_seed, make_rng
from dexdata.sim.schema import LIFT_ENGINE_COLUMNS

log = logging.getLogger(__name__)

KEYS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id")
GRASP_COLUMNS = [f.name for f in grasp_schema.GRASP_FIELDS]


@dataclass(frozen=True)
class HandJoints:
    """What the table-building steps need of a hand: its name, actuated joints and their limits
    (from the model step alone: no spheres, pair pruning or kernels, unlike HandGeometry)."""
    name: str
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray

    @staticmethod
    def load(hand_dir: str | Path) -> "HandJoints":
        spec, model, _ = hand_folders.load_model_dir(Path(hand_dir) / "model")
        kin = HandKinematics(model, dtype=torch.float64)
        lo, hi = kin.joint_limits()
        return HandJoints(spec.name, list(kin.actuated_names), lo.numpy(), hi.numpy())


def _read(path: str | Path, what: str) -> pa.Table:
    return read_parquet(path, f"{what} is missing")


def _key(row: dict) -> tuple:
    return tuple(row[k] for k in KEYS)


def _object_dirs(object_dirs: Sequence[str | Path]) -> dict[str, Path]:
    return {Path(d).name: Path(d) for d in object_dirs}


def _dataset_table(hand: HandJoints, grasps: list[dict], trajectories: dict[tuple, dict],
                   results: dict[tuple, dict], point_index: list[int], round_index: int, source: str,
                   frame_names: list[str], num_frames: int, engine_labels: bool = False) -> pa.Table:
    schema = gen_schema.dataset_schema(hand.name, list(hand.joint_names), frame_names, num_frames, engine_labels)
    engine_cols = LIFT_ENGINE_COLUMNS if engine_labels else ()
    cols: dict[str, list] = {f.name: [] for f in schema}
    for g, p in zip(grasps, point_index):
        k = _key(g)
        t, r = trajectories[k], results[k]
        for c in GRASP_COLUMNS:
            cols[c].append(g[c])
        cols["round"].append(int(g.get("round", round_index)))
        cols["source"].append(g.get("source", source))
        cols["point_index"].append(int(p))
        cols["frames"].append(t["frames"])
        for c in ("key_frame", "base_quat_wxyz_world", "control_hz"):
            cols[c].append(t[c])
        cols["lift_height_m"].append(float(r["lift_height_m"]))
        cols["num_contact_fingers"].append(int(r["num_contact_fingers"]))
        for c in engine_cols:
            cols[c].append(r[c])
    cols["demo_id"] = gen_schema.demo_ids(cols)
    table = pa.Table.from_pydict(cols, schema=schema)
    errors = gen_schema.validate_table(table, schema)
    if errors:
        raise ValueError("; ".join(errors))
    return table


def _frame_layout(trajectory_tables: list[pa.Table], hand: str) -> tuple[list[str], int]:
    """Frame names and frame count of the first table that records them for ``hand``."""
    for t in trajectory_tables:
        meta = t.schema.metadata or {}
        names = json.loads(meta.get(b"dexdata.frame_names", b"{}") or b"{}").get(hand)
        typ = t.schema.field("frames").type
        if names:
            return list(names), typ.list_size
    return [], 0


def _associated(hand_dir: Path, grasps: pa.Table, object_dirs: Sequence[str | Path], where: str) -> list[int]:
    if not grasps.num_rows:
        return []
    assoc = associate_grasps(grasps, list(object_dirs), HandHeading.load(hand_dir), where=where)
    return [int(i) for i in assoc.column("point_index").to_pylist()]


def _engine_labels(sim_tables: list[pa.Table], where: str) -> bool:
    """Whether the simulate tables carry the engine label columns (``simulate.require``): all or none."""
    has = {all(c in t.schema.names for c in LIFT_ENGINE_COLUMNS) for t in sim_tables}
    if len(has) > 1:
        raise ValueError(f"{where}: some simulate tables have the engine label columns (simulate.require) and "
                         "some do not (tables of two configs)")
    return has == {True}


def _successful(grasps: pa.Table, traj_tables: list[pa.Table], sim_tables: list[pa.Table]):
    """Rows of ``grasps`` whose trajectory the simulator labelled successful, with both lookups."""
    trajectories = {_key(r): r for t in traj_tables for r in t.to_pylist()}
    results = {_key(r): r for t in sim_tables for r in t.to_pylist()}
    rows = [g for g in grasps.to_pylist() if _key(g) in results and results[_key(g)]["success"]]
    missing = [g for g in rows if _key(g) not in trajectories]
    if missing:
        raise ValueError(f"a labelled grasp has no trajectory: {_key(missing[0])}")
    return rows, trajectories, results


def seed_dataset(hand_dir: str | Path, seed_paths: Sequence[str | Path], traj_paths: Sequence[str | Path],
                 sim_paths: Sequence[str | Path], object_dirs: Sequence[str | Path], out_path: str | Path,
                 summary_path: str | Path | None = None) -> dict[str, Any]:
    """Round 0: every seed grasp of one hand whose lift trajectory succeeded in the simulator."""
    hand_dir = Path(hand_dir)
    hand = HandJoints.load(hand_dir)
    grasps = [_read(p, "seed grasp table") for p in seed_paths]
    grasps = pa.concat_tables([g.select(GRASP_COLUMNS).cast(grasp_schema.grasp_schema({hand.name: hand.joint_names}))
                               for g in grasps]) if grasps else grasp_schema.grasp_schema({}).empty_table()
    trajs = [_read(p, "trajectory table") for p in traj_paths]
    sims = [_read(p, "simulate table") for p in sim_paths]
    rows, trajectories, results = _successful(grasps, trajs, sims)
    frame_names, num_frames = _frame_layout(trajs, hand.name)
    ok = pa.Table.from_pylist(rows, schema=grasps.schema) if rows else grasps.schema.empty_table()
    points = _associated(hand_dir, ok, object_dirs, "seed successes")
    table = _dataset_table(hand, rows, trajectories, results, points, 0, "seed", frame_names, num_frames,
                           _engine_labels(sims, str(out_path)))
    write_parquet(out_path, table)
    summary = {"hand": hand.name, "round": 0, "size": table.num_rows, "new": table.num_rows,
               "seed_grasps": grasps.num_rows, "rollouts": sum(t.num_rows for t in sims),
               "success_rate": table.num_rows / max(1, sum(t.num_rows for t in sims))}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s round 0: %d seed demonstrations of %d rollouts", hand.name, table.num_rows, summary["rollouts"])
    return summary


# -- training ------------------------------------------------------------------------------------
def model_spec(hand: HandGeometry, model_cfg: dict[str, Any], num_points: int):
    """The network's shape from the ``generate.model`` block and the clouds' size (objects.point_cloud)."""
    cfg = dict(model_cfg)
    return ModelSpec(pose_dim=9 + hand.num_dof, num_frames=1,
                     pointnet_layers=tuple(cfg.get("pointnet_layers", (3, 64, 128, 1024, 256))),
                     cvae_layers=tuple(cfg.get("cvae_layers", (256, 512, 256))),
                     latent_dim=int(cfg.get("latent_dim", 256)), conditions=tuple(cfg.get("conditions", ("point",))),
                     num_points=int(num_points), global_points=min(int(num_points), int(cfg.get("global_points", 1024))))


def train_round(hand_dir: str | Path, dataset_path: str | Path, object_dirs: Sequence[str | Path],
                model_cfg: dict[str, Any], train_cfg: dict[str, Any], seed: int, round_index: int, device: str,
                out_checkpoint: str | Path, curves_csv: str | Path, curves_png: str | Path) -> dict[str, Any]:
    """Train DexSimple on one hand's round r-1 dataset; write the checkpoint and its curves.

    An empty dataset (no success to learn from) writes an *untrained* checkpoint (no weights,
    ``trained: false``) with a warning: the round then proposes nothing for this hand and its
    dataset stays as it was, while the other hands' rounds go on."""
    hand = HandGeometry.load(hand_dir, device)
    table = _read(dataset_path, "round dataset")
    if not table.num_rows:

        log.warning("%s round %d: %s is empty, no success to train DexSimple on: this hand proposes nothing "
                    "this round", hand.name, round_index, dataset_path)
        provenance = {"round": int(round_index), "dataset": str(dataset_path), "dataset_rows": 0, "seed": int(seed)}
        save_untrained(out_checkpoint, hand, provenance)
        write_curves([], curves_csv, curves_png, f"DexSimple {hand.name}, round {round_index}: no training data")
        return provenance
    codec = PoseCodec(hand.lower, hand.upper, float(model_cfg.get("pos_scale_m", 0.05)))
    data = pose_set(table, _object_dirs(object_dirs), codec, hand.device,
                    point_index=np.asarray(table.column("point_index").to_pylist()), where=str(dataset_path))
    params = TrainParams.from_config(train_cfg)
    torch.manual_seed(derive_seed(seed, "dexsimple_init", hand.name, round_index) % (2**63))
    model = DexSimple(model_spec(hand, model_cfg, data.points_objc_m.shape[1])).to(hand.device)
    t0 = time.perf_counter()
    history = train_dexsimple(model, hand, codec, data, params, derive_seed(seed, "dexsimple_train", hand.name,
                                                                            round_index))
    seconds = time.perf_counter() - t0
    provenance = {"round": int(round_index), "dataset": str(dataset_path), "dataset_rows": table.num_rows,
                  "data_sha256": data.digest(), "model_config_sha256": config_hash(model_cfg),
                  "train_config_sha256": config_hash(train_cfg), "seed": int(seed), "device": str(device),
                  "seconds": seconds}
    save_checkpoint(out_checkpoint, model, hand, codec, params, history, provenance)
    write_curves(history, curves_csv, curves_png, f"DexSimple {hand.name}, round {round_index}: "
                                                  f"{table.num_rows} poses, {params.steps} steps")
    log.info("%s round %d: trained on %d poses in %.1f s, loss %.4g -> %.4g", hand.name, round_index,
             table.num_rows, seconds, history[0]["loss"], history[-1]["loss"])
    return provenance


# -- proposals -----------------------------------------------------------------------------------
def num_proposals(dataset_size: int, gen_cfg: dict[str, Any]) -> int:
    """pi x |round r-1|, capped at ``max_proposals`` (per hand and round)."""
    n = int(math.ceil(float(gen_cfg["scaling_ratio"]) * dataset_size))
    cap = gen_cfg.get("max_proposals")
    return min(n, int(cap)) if cap is not None else n


def sample_poses(ckpt, hand: HandGeometry, conditions: pa.Table, object_dirs: dict[str, Path],
                 generator: torch.Generator, batch_size: int = 4096) -> dict[str, np.ndarray]:
    """Decode one pose per condition row; world-frame root pose (position, rot6d), joints clipped
    to the limits."""
    rows = conditions.to_pylist()
    if not rows:
        return {"root_pos": np.zeros((0, 3)), "root_rot6d": np.zeros((0, 6)), "q": np.zeros((0, hand.num_dof))}
    keys = sorted({(r["object_id"], float(r["scale_m"]), int(r["pose_id"])) for r in rows})
    index = {k: i for i, k in enumerate(keys)}
    first = {}
    for r in rows:
        first.setdefault((r["object_id"], float(r["scale_m"]), int(r["pose_id"])), r)
    cache: dict[str, np.ndarray] = {}
    clouds = []
    for k in keys:
        if k[0] not in object_dirs:
            raise ValueError(f"conditions name object {k[0]!r}, which is not among the inputs")
        cache.setdefault(k[0], load_points_obj(object_dirs[k[0]]))
        clouds.append(posed_points(cache[k[0]], k[1], first[k]["object_quat_wxyz_world"]))
    dev = hand.device
    points = torch.as_tensor(np.stack(clouds), device=dev, dtype=torch.float32)
    item = torch.as_tensor([index[(r["object_id"], float(r["scale_m"]), int(r["pose_id"]))] for r in rows],
                           device=dev)
    pidx = torch.as_tensor([int(r["point_index"]) for r in rows], device=dev)
    out = {"root_pos": [], "root_rot6d": [], "q": []}
    for s in range(0, len(rows), batch_size):
        sl = slice(s, s + batch_size)
        x = ckpt.model.sample(points, Conditions(obj_index=item[sl], point_index=pidx[sl]), generator=generator)
        pos, rot, q = ckpt.codec.decode(x[:, 0])
        origin = torch.as_tensor([r["object_pos_world_m"] for r in rows[sl]], device=dev, dtype=torch.float32)
        out["root_pos"].append((pos + origin).cpu().numpy())
        out["root_rot6d"].append(torch.cat([rot[:, :, 0], rot[:, :, 1]], -1).cpu().numpy())
        out["q"].append(torch.minimum(torch.maximum(q, hand.lower), hand.upper).cpu().numpy())
    return {k: np.concatenate(v) for k, v in out.items()}


def propose_round(hand_dir: str | Path, checkpoint: str | Path, dataset_path: str | Path,
                  object_dirs: Sequence[str | Path], grasp_cfg: dict[str, Any], gen_cfg: dict[str, Any], seed: int,
                  round_index: int, device: str, out_path: str | Path,
                  summary_path: str | Path | None = None) -> dict[str, Any]:
    """Proposals of round r for one hand: debiased conditions, DexSimple samples, E_post refinement,
    the energy thresholds ``gen_cfg['keep']``; written as a grasp table (+ ``point_index``,
    ``proposal_id``, and the sampled pose's energies before refinement)."""
    hand_dir = Path(hand_dir)
    hand = HandGeometry.load(hand_dir, device)
    dataset = _read(dataset_path, "round dataset")
    ckpt = load_checkpoint(checkpoint, hand)
    dirs = _object_dirs(object_dirs)
    n = num_proposals(dataset.num_rows, gen_cfg) if ckpt.model is not None else 0
    scene = grasp_cfg["scene"]
    scales, per_scale = list(grasp_cfg["scales"]), int(grasp_cfg["poses_per_scale"])
    t0 = time.perf_counter()
    # the point counts from the dataset's stored associated points (no second association pass)
    clouds = PointClouds(list(dirs.values()))
    counts = point_counts_table(point_indices_by_object(dataset.select(["object_id", "point_index"])),
                                {o: clouds.num_points(o) for o in clouds.object_ids})
    conditions = conditions_from_counts(counts, scene_rows(list(clouds.dirs.values()), scales, scene, per_scale),
                                        hand.name, n, make_rng(seed, "debias", hand.name, round_index), clouds,
                                        DebiasParams.from_config(gen_cfg.get("debias", {})))
    t_cond = time.perf_counter() - t0
    gen = torch.Generator(device=hand.device).manual_seed(derive_seed(seed, "dexsimple_sample", hand.name,
                                                                      round_index) % (2**63))
    t0 = time.perf_counter()
    sampled = sample_poses(ckpt, hand, conditions, dirs, gen)
    t_sample = time.perf_counter() - t0
    items = shard_items(list(dirs.values()), scales, scene, per_scale)
    item_of = {(it.object_id, it.scale_m, it.pose_id): k for k, it in enumerate(items)}
    crow = conditions.to_pylist()
    item_index = np.array([item_of[(r["object_id"], float(r["scale_m"]), int(r["pose_id"]))] for r in crow], int)
    post_cfg = {**gen_cfg["post_opt"], "max_dist_m": grasp_cfg.get("max_dist_m", 1.0)}
    res, post_summary = post_optimise(hand, items, item_index, sampled["root_pos"], sampled["root_rot6d"],
                                      sampled["q"], post_cfg, seed, scene, f"round{round_index}")
    keep = np.zeros(0, bool)
    if len(crow):
        terms = {k: torch.as_tensor(res[k]) for k in (*TERMS, "energy")}
        keep = (within_limits(terms, gen_cfg["keep"], "generate.keep") & torch.as_tensor(res["valid"])).numpy()
    rot = rot6d_to_matrix(torch.as_tensor(res["root_rot6d"])).numpy() if len(crow) else np.zeros((0, 3, 3))
    group_count: Counter = Counter()
    extra = [pa.field("point_index", pa.int32()), pa.field("proposal_id", pa.int64())]
    schema = grasp_schema.grasp_schema({hand.name: list(hand.joint_names)}, extra)
    cols: dict[str, list] = {f.name: [] for f in schema}
    for i in np.flatnonzero(keep):
        r, it = crow[i], items[item_index[i]]
        group = (it.object_id, it.scale_m, it.pose_id)
        append_grasp_row(cols, it, scene, hand.name, round_index * gen_schema.GRASP_ID_STRIDE + group_count[group],
                         res, i, rot[i])
        group_count[group] += 1
        cols["point_index"].append(int(r["point_index"]))
        cols["proposal_id"].append(int(r["proposal_id"]))
    table = pa.Table.from_pydict(cols, schema=schema)
    write_parquet(out_path, table)
    summary = {"hand": hand.name, "round": int(round_index), "dataset_size": dataset.num_rows, "proposals": n,
               "kept": table.num_rows, "non_finite": post_summary["non_finite"],
               "seconds_conditions": t_cond, "seconds_sample": t_sample, "seconds_post_opt": post_summary["seconds"],
               "proposals_per_s_sample": n / t_sample if t_sample > 0 else 0.0,
               "objects_with_proposals": len({r["object_id"] for r in crow})}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s round %d: %d proposals (sampled in %.2f s, post-optimised in %.1f s), %d kept", hand.name,
             round_index, n, t_sample, post_summary["seconds"], table.num_rows)
    return summary


# -- merge ---------------------------------------------------------------------------------------
def rebalance(new_rows: list[dict], previous: pa.Table, max_per_item: int | None, rng: np.random.Generator) -> list[dict]:
    """New successes, with items (object, scale, pose) capped at ``max_per_item`` rows in total.

    Rows of earlier rounds are never dropped (round r-1 is a subset of round r); an item that would
    pass the cap keeps a seeded random subset of its new rows."""
    return capped(new_rows, previous, ("object_id", "scale_m", "pose_id"), max_per_item, rng)



def merge_round(hand_dir: str | Path, previous_path: str | Path, proposals_path: str | Path,
                trajectories_paths: Sequence[str | Path], simulate_paths: Sequence[str | Path],
                object_dirs: Sequence[str | Path], gen_cfg: dict[str, Any], seed: int, round_index: int,
                out_path: str | Path, summary_path: str | Path | None = None) -> dict[str, Any]:
    """Round r's dataset: round r-1's rows, then the round's successful proposals, rebalanced.
    ``trajectories_paths`` / ``simulate_paths``: the round's shards (one or more), in the same order."""
    hand_dir = Path(hand_dir)
    hand = HandJoints.load(hand_dir)
    previous = _read(previous_path, "previous round dataset")
    proposals = _read(proposals_path, "proposal table")
    if len(trajectories_paths) != len(simulate_paths):
        raise ValueError(f"{out_path}: {len(trajectories_paths)} trajectory tables but {len(simulate_paths)} label tables")
    trajs = [_read(p, "trajectory table") for p in trajectories_paths]
    sims = [_read(p, "simulate table") for p in simulate_paths]
    planned = sum(t.num_rows for t in trajs)
    if planned != proposals.num_rows:
        raise ValueError(f"{out_path}: the trajectory shards hold {planned} rows, the proposals {proposals.num_rows} "
                         "(a shard missing, or one from another round)")
    sim = pa.concat_tables(sims, promote_options="permissive") if len(sims) > 1 else sims[0]
    rows, trajectories, results = _successful(proposals, trajs, sims)
    max_per_item = gen_cfg.get("rebalance", {}).get("max_per_item")
    kept = rebalance(rows, previous, max_per_item, make_rng(seed, "rebalance", hand.name, round_index))
    frame_names, num_frames = _frame_layout([*trajs, previous], hand.name)
    if not frame_names:
        meta = json.loads((previous.schema.metadata or {}).get(b"dexdata.frame_names", b"{}"))
        frame_names, num_frames = meta.get(hand.name, []), previous.schema.field("frames").type.list_size
    for r in kept:
        r["round"], r["source"] = round_index, "generated"
    # the associated point of the refined key pose (the column's meaning), not the condition point
    # the proposal was sampled for: the pose may have moved, and the next round trains on this one
    kept_table = pa.Table.from_pylist([{c: r[c] for c in GRASP_COLUMNS} for r in kept],
                                      schema=grasp_schema.grasp_schema({hand.name: list(hand.joint_names)}))
    points = _associated(hand_dir, kept_table, object_dirs, f"round {round_index} successes")
    new = _dataset_table(hand, kept, trajectories, results, points, round_index, "generated", frame_names,
                         num_frames, _engine_labels(sims, str(out_path)))
    table = pa.concat_tables([previous.cast(new.schema), new])
    dup = [k for k, c in Counter(table.column("demo_id").to_pylist()).items() if c > 1]
    if dup:
        raise ValueError(f"{out_path}: duplicate demonstrations {dup[:3]} (a proposal id collides with round r-1)")
    write_parquet(out_path, table)
    summary = {"hand": hand.name, "round": int(round_index), "size": table.num_rows, "previous": previous.num_rows,
               "new": new.num_rows, "proposals_kept": proposals.num_rows, "rollouts": sim.num_rows,
               "successes": len(rows), "dropped_by_rebalance": len(rows) - len(kept),
               "success_rate": len(rows) / sim.num_rows if sim.num_rows else 0.0,
               "failure_reasons": dict(Counter(sim.column("failure_reason").to_pylist())) if sim.num_rows else {}}
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s round %d: %d -> %d demonstrations (%d successes of %d rollouts)", hand.name, round_index,
             previous.num_rows, table.num_rows, len(rows), sim.num_rows)
    return summary


# -- summary -------------------------------------------------------------------------------------
SUMMARY_COLUMNS = ("task", "hand", "round", "size", "new", "proposals", "proposals_kept", "rollouts", "success_rate",
                   "h_mean", "h_std", "h_mean_100", "h_std_100")


def summarise_rounds(hand_dirs: Sequence[str | Path], dataset_paths: Sequence[str | Path],
                     round_summaries: Sequence[str | Path], proposal_summaries: Sequence[str | Path],
                     object_dirs: Sequence[str | Path], out_json: str | Path, out_csv: str | Path,
                     report_dir: str | Path, articulation_keys: Sequence[str | Path] = (),
                     articulation_round_summaries: Sequence[str | Path] = (),
                     articulation_proposal_summaries: Sequence[str | Path] = ()) -> dict[str, Any]:
    """Per (task, hand, round): dataset size, new rows, proposals, success rate of the round's rollouts and
    the dataset's joint entropy (10,000 bins, which saturates at log(size) on small sets, and 100
    bins); the debias report (joint histograms round 0 vs last, coverage,
    entropy per round) per hand under ``report_dir/<hand>/``."""
    hands = {Path(h).name: Path(h) for h in hand_dirs}
    stats = {}
    for p in round_summaries:
        s = json.loads(Path(p).read_text())
        stats[(s["hand"], int(s["round"]))] = s
    for p in proposal_summaries:
        s = json.loads(Path(p).read_text())
        stats.setdefault((s["hand"], int(s["round"])), {}).update(proposals=s["proposals"])
    rows, by_hand, joints = [], {}, {}
    for p in dataset_paths:
        t = _read(p, "round dataset")
        hand_name = Path(p).parent.parent.name
        rnd = int(Path(p).parent.name.removeprefix("round-"))
        if hand_name not in joints:
            joints[hand_name] = HandJoints.load(hands[hand_name])
        hand = joints[hand_name]
        q = np.asarray(t.column("joint_pos_rad").to_pylist(), float).reshape(t.num_rows, len(hand.joint_names))
        lo, hi = hand.lower, hand.upper
        hm, hs = entropy_summary(q, lo, hi) if t.num_rows else (0.0, 0.0)
        hm100, hs100 = entropy_summary(q, lo, hi, 100) if t.num_rows else (0.0, 0.0)
        s = stats.get((hand_name, rnd), {})
        rows.append({"task": "lift", "hand": hand_name, "round": rnd, "size": t.num_rows, "new": int(s.get("new", t.num_rows)),
                     "proposals": int(s.get("proposals", 0)), "proposals_kept": int(s.get("proposals_kept", 0)),
                     "rollouts": int(s.get("rollouts", 0)), "success_rate": float(s.get("success_rate", 0.0)),
                     "h_mean": float(hm), "h_std": float(hs), "h_mean_100": float(hm100),
                     "h_std_100": float(hs100)})
        by_hand.setdefault(hand_name, {})[rnd] = t.select(GRASP_COLUMNS)
    rows.sort(key=lambda r: (r["hand"], r["round"]))
    limits = {}
    for p in articulation_keys:
        name = Path(p).parent.parent.name
        if name not in joints:
            joints[name] = HandJoints.load(hands[name])
        limits[name] = (joints[name].lower, joints[name].upper)
    rows += arti_rounds.summary_rows(articulation_keys, articulation_round_summaries,
                                     articulation_proposal_summaries, limits)
    reports = {}
    Path(report_dir).mkdir(parents=True, exist_ok=True)  # the rule's output, even when every round is empty
    for hand_name, rounds in sorted(by_hand.items()):
        nonempty = {r: t for r, t in rounds.items() if t.num_rows}
        if nonempty:
            reports[hand_name] = write_debias_report(nonempty, object_dirs, hands[hand_name],
                                                     Path(report_dir) / hand_name)
    with atomic_path(out_csv) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(SUMMARY_COLUMNS))
            w.writeheader()
            w.writerows(rows)
    out = {"rounds": rows, "debias": {h: {k: r[k] for k in ("coverage_mean_before", "coverage_mean_after")}
                                      for h, r in reports.items()}}
    write_json(out_json, out)
    return out
