"""Single-frame grasp synthesis on held-out objects: the paper's table "Grasping synthesis".

For one hand (:func:`evaluate_synthesis`, the rule ``evaluate_synthesis``):

1. **Split.** Objects are train or test by the objects index's ``split`` column
   (``assets/objects.parquet``, decided from the object id alone).
2. **Training set.** The hand's seed grasps (``seed/<hand>/shard-*.parquet``) of train-split
   objects: every kept seed grasp (``evaluate.train_on: kept``, default) or only those that passed
   the seed stage's own SAPIEN test with penetration < 5 mm (``success``). A seed grasp of a test
   object is never used.
3. **Models.** One DexSimple per variant: ``full`` (``generate.train.weights``), ``no_sdf``
   (w_sdf = 0), ``no_dis`` (w_dis = 0). No condition besides the object feature f_obj (the paper
   trains this benchmark "omitting conditioning", one frame). Every variant starts from the same
   initial weights and sees the same batches, so only the loss differs. Network shape from
   ``generate.model``, training from ``generate.train`` with ``evaluate.steps`` steps.
4. **Samples.** Test items are the test objects at ``grasp.scales`` in their first
   ``grasp.poses_per_scale`` stable poses on the table (``grasp.scene``), as the seed stage makes
   them; ``evaluate.samples_per_item`` poses per item with z ~ N(0, I) (the same draws for every
   variant), joints clipped to the limits.
5. **Metrics.** Every sample as drawn (``post_opt`` false) and after E_post
   (:func:`dexdata.generate.postopt.post_optimise`, ``generate.post_opt``: no force-closure term) goes
   through :func:`dexdata.metrics.grasps.evaluate_grasps`: SAPIEN six-direction test (SR, both
   definitions), Q1, max penetration, joint entropy.

Outputs: the results table (:mod:`dexdata.evaluate.schema`, Parquet, one row per (variant,
post_opt)), a JSON summary (the rows, sizes, object lists, machine), the per-grasp table (grasp
schema + ``variant``, ``post_opt`` + metric columns) and per variant ``<models_dir>/<variant>.pt``
with ``<variant>_curves.csv`` / ``.png``. :func:`write_report` merges hands into CSV + Markdown.
"""

from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from dexdata.errors import DexdataError
from dexdata.evaluate import schema as eval_schema
from dexdata.evaluate.curve import check_train_sizes, curve_markdown, model_name, nested_subsets, write_learning_curve
from dexdata.generate.postopt import post_optimise
from dexdata.generate.stage import model_spec, sample_poses
from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.batch import append_grasp_row
from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
from dexdata.io import atomic_path, write_json, write_parquet
from dexdata.machine import describe
from dexdata.metrics.grasps import evaluate_grasps, METRIC_FIELDS, with_metrics
from dexdata.model.cvae import DexSimple
from dexdata.model.data import pose_set
from dexdata.model.losses import LossWeights
from dexdata.model.pose import PoseCodec
from dexdata.model.train import Checkpoint, config_hash, save_checkpoint, train_dexsimple, TrainParams, write_curves
from dexdata.objects.items import shard_items
from dexdata.seed.stage import object_rows
from dexdata.seeding import derive_seed

log = logging.getLogger(__name__)

GRASP_COLUMNS = [f.name for f in grasp_schema.GRASP_FIELDS]
# loss weights each ablation sets to zero
ABLATIONS = {"no_sdf": "sdf", "no_dis": "dis"}
TRAIN_ON = ("kept", "success")
PENETRATION_LIMIT_M = 0.005


class EvaluationError(DexdataError):
    """An input of the evaluation cannot be used (names the file and the reason)."""


@dataclass(frozen=True)
class EvalParams:
    """The ``evaluate`` config block (without ``hands``, which the rule file reads)."""
    train_on: str = "kept"
    steps: int = 300
    samples_per_item: int = 64
    ablations: tuple[str, ...] = ("no_sdf", "no_dis")
    # null: one model per variant on every training pose; else the learning curve's sizes
    train_sizes: tuple[int, ...] | None = None
    # null: every model trains ``steps`` steps; else at least this many passes over its training
    # poses (steps = max(steps, ceil(epochs x poses / batch_size))): a curve's larger sets are not
    # under-fitted by a budget sized for its smallest
    epochs: float | None = None

    def __post_init__(self):
        if self.train_on not in TRAIN_ON:
            raise ValueError(f"evaluate.train_on: {self.train_on!r} is not one of {list(TRAIN_ON)}")
        unknown = sorted(set(self.ablations) - set(ABLATIONS))
        if unknown:
            raise ValueError(f"evaluate.ablations: unknown {unknown} (known: {sorted(ABLATIONS)})")
        if self.steps < 1 or self.samples_per_item < 1:
            raise ValueError(f"evaluate: steps and samples_per_item must be >= 1 ({self})")
        if self.epochs is not None and not (np.isfinite(self.epochs) and self.epochs > 0):
            raise ValueError(f"evaluate.epochs: {self.epochs!r} is not a positive number (or null)")
        if self.train_sizes is not None:
            object.__setattr__(self, "train_sizes", check_train_sizes(self.train_sizes))

    def train_steps(self, num_poses: int, batch_size: int) -> int:
        """Adam steps of a model trained on ``num_poses`` poses in batches of ``batch_size``."""
        if self.epochs is None:
            return self.steps
        return max(self.steps, math.ceil(self.epochs * num_poses / batch_size))

    @property
    def variants(self) -> tuple[str, ...]:
        return ("full", *[a for a in ABLATIONS if a in self.ablations])

    @staticmethod
    def from_config(cfg: dict[str, Any]) -> "EvalParams":
        cfg = {k: v for k, v in dict(cfg).items() if k != "hands"}
        known = set(EvalParams.__dataclass_fields__)
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ValueError(f"evaluate: unknown keys {unknown}")
        if "ablations" in cfg:
            cfg["ablations"] = tuple(cfg["ablations"])
        return EvalParams(**cfg)


def variant_weights(train_cfg: dict[str, Any], variant: str) -> dict[str, float]:
    """The loss weights of a variant: ``generate.train.weights`` with the ablated term at 0."""
    from dataclasses import asdict


    weights = {**asdict(LossWeights()), **dict(train_cfg.get("weights", {}))}
    if variant in ABLATIONS:
        weights[ABLATIONS[variant]] = 0.0
    elif variant != "full":
        raise ValueError(f"unknown variant {variant!r} (known: full, {', '.join(ABLATIONS)})")
    return weights


# -- inputs --------------------------------------------------------------------------------------
def read_splits(objects_index: str | Path) -> dict[str, str]:
    """object id -> ``train`` | ``test`` from the objects index."""
    path = Path(objects_index)
    if not path.is_file():
        raise EvaluationError(f"{path}: objects index is missing (run the asset stage)")
    try:
        table = pq.read_table(path, columns=None)
    except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
        raise EvaluationError(f"{path}: not a readable Parquet file ({exc})") from exc
    missing = [c for c in ("object_id", "split") if c not in table.column_names]
    if missing:
        raise EvaluationError(f"{path}: the objects index lacks the column(s) {missing}")
    splits: dict[str, str] = {}
    for oid, split in zip(table.column("object_id").to_pylist(), table.column("split").to_pylist()):
        if split not in ("train", "test"):
            raise EvaluationError(f"{path}: object {oid!r} has split {split!r} (expected train or test)")
        if splits.setdefault(oid, split) != split:
            raise EvaluationError(f"{path}: object {oid!r} is in both splits")
    return splits


def read_training_grasps(seed_paths: Sequence[str | Path], hand_name: str, joint_names: list[str],
                         train_ids: set[str], train_on: str) -> pa.Table:
    """The seed grasps of ``hand_name`` on train-split objects (grasp columns), per ``train_on``."""
    parts = []
    want = grasp_schema.grasp_schema({hand_name: list(joint_names)})
    for p in map(Path, seed_paths):
        if not p.is_file():
            raise EvaluationError(f"{p}: seed grasp table is missing")
        try:
            t = pq.read_table(p)
        except Exception as exc:  # noqa: BLE001
            raise EvaluationError(f"{p}: not a readable Parquet file ({exc})") from exc
        missing = [c for c in GRASP_COLUMNS if c not in t.column_names]
        if missing:
            raise EvaluationError(f"{p}: not a grasp table, missing columns {missing}")
        try:
            names = grasp_schema.joint_names_of(t.schema).get(hand_name)
        except ValueError as exc:
            raise EvaluationError(f"{p}: {exc}") from exc
        if t.num_rows and names != list(joint_names):
            raise EvaluationError(f"{p}: joint names of {hand_name!r} are {names}, the hand has {list(joint_names)}")
        rows = np.array([h == hand_name and o in train_ids for h, o in
                         zip(t.column("hand").to_pylist(), t.column("object_id").to_pylist())], bool)
        if train_on == "success" and t.num_rows:
            for c in ("sim_success_any", "max_penetration_m"):
                if c not in t.column_names:
                    raise EvaluationError(f"{p}: evaluate.train_on is 'success' but the table has no {c!r} "
                                          "column (seed grasps without metrics: set grasp.metrics.simulate)")
            ok = np.array([bool(v) for v in t.column("sim_success_any").fill_null(False).to_pylist()], bool)
            rows &= ok & (np.asarray(t.column("max_penetration_m").to_pylist(), float) < PENETRATION_LIMIT_M)
        parts.append(t.filter(pa.array(rows)).select(GRASP_COLUMNS).cast(want))
    return pa.concat_tables(parts) if parts else want.empty_table()


def held_out_items(test_dirs: list[Path], grasp_cfg: dict[str, Any]):
    """The test split's (object, scale, stable pose) items, as the seed stage builds its items."""
    return shard_items(test_dirs, list(grasp_cfg["scales"]), grasp_cfg["scene"], int(grasp_cfg["poses_per_scale"]))


def _conditions(items, n_per: int) -> pa.Table:
    """One condition row per sample: the item's pose (``point_index`` unused: no point condition)."""
    rows = []
    for it in items:
        for _ in range(n_per):
            rows.append({"object_id": it.object_id, "scale_m": float(it.scale_m), "pose_id": int(it.pose_id),
                         "object_pos_world_m": it.object_pos_world.astype(float).tolist(),
                         "object_quat_wxyz_world": it.object_quat_wxyz_world.astype(float).tolist(),
                         "point_index": 0})
    return pa.Table.from_pylist(rows)


def _grasp_extra_fields(train_size: int | None) -> list:
    return eval_schema.GRASP_EXTRA_FIELDS if train_size is None else eval_schema.CURVE_GRASP_EXTRA_FIELDS


def _grasp_table(hand, items, item_index: np.ndarray, res: dict[str, np.ndarray], mask: np.ndarray, scene: str,
                 variant: str, post_opt: bool, n_per: int, train_size: int | None = None) -> pa.Table:
    """The ``mask`` rows of a post_optimise result as a grasp table (+ variant, post_opt, and
    train_size on a learning curve)."""
    schema = grasp_schema.grasp_schema({hand.name: list(hand.joint_names)}, _grasp_extra_fields(train_size))
    cols: dict[str, list] = {f.name: [] for f in schema}
    idx = np.flatnonzero(mask)
    rot = rot6d_to_matrix(torch.as_tensor(res["root_rot6d"][idx])).numpy() if len(idx) else np.zeros((0, 3, 3))
    for j, i in enumerate(idx):
        append_grasp_row(cols, items[item_index[i]], scene, hand.name, int(i % n_per), res, i, rot[j])
        cols["variant"].append(variant)
        cols["post_opt"].append(bool(post_opt))
        if train_size is not None:
            cols["train_size"].append(int(train_size))
    return pa.Table.from_pydict(cols, schema=schema)


@dataclass(frozen=True)
class _TestSet:
    """The test items and what every model's samples share: one condition row per sample
    (``item_index[i]``: the item of sample i), the scene and the metrics' object rows."""
    items: list
    conditions: pa.Table
    item_index: np.ndarray  # (S,)
    n_per: int
    scene: str
    object_rows: Any


METRIC_KEYS = ("q1_mean", "q1_valid_mean", "pen_mean_mm", "pen_max_mm", "pen_ok_rate", "h_mean", "h_std",
               "h_mean_100", "h_std_100")
RATE_KEYS = ("sr_all6", "sr_any", "sim_all6", "sim_any")


def _measure(ckpt: Checkpoint, hand, test: _TestSet, dirs: dict[str, Path], workdir: Path, metric_cfg: dict,
             post_cfg: dict, seed: int, base: dict[str, Any], train_size: int | None):
    """One trained model: its samples as drawn and after E_post, measured; (result rows, grasp tables).

    ``base`` holds the row's model columns (hand, variant, train_size, weights, sizes, loss,
    seconds_train). The z draws and E_post's draws are the same for every model."""
    gen = torch.Generator(device=hand.device).manual_seed(derive_seed(seed, "evaluate_sample", hand.name) % (2**63))
    t0 = time.perf_counter()
    sampled = sample_poses(ckpt, hand, test.conditions, dirs, gen)
    seconds_sample = time.perf_counter() - t0
    args = (sampled["root_pos"], sampled["root_rot6d"], sampled["q"])
    # as sampled: zero refinement steps measure the samples' energies (and contacts) only
    # (the refinement's random draws are the same for every variant: only the model differs)
    raw, _ = post_optimise(hand, test.items, test.item_index, *args, {**post_cfg, "steps": 0}, seed, test.scene,
                           "evaluate")
    refined, post_summary = post_optimise(hand, test.items, test.item_index, *args, post_cfg, seed, test.scene,
                                          "evaluate")
    rows, tables = [], []
    for post_opt, res in ((False, raw), (True, refined)):
        finite = res["valid"] & np.isfinite(res["root_pos"]).all(1) & np.isfinite(res["q"]).all(1) \
            & np.isfinite(res["root_rot6d"]).all(1)
        grasps = _grasp_table(hand, test.items, test.item_index, res, finite, test.scene, base["variant"], post_opt,
                              test.n_per, train_size)
        t0 = time.perf_counter()
        if grasps.num_rows:
            per_grasp, summary = evaluate_grasps(grasps, workdir, metric_cfg, simulate=True,
                                                 object_rows=test.object_rows)
            s = summary["hands"][hand.name]
            tables.append(with_metrics(grasps, per_grasp))
        else:
            s = {k: 0.0 for k in RATE_KEYS + METRIC_KEYS}
        seconds_metrics = time.perf_counter() - t0
        n, m = len(test.item_index), grasps.num_rows
        share = m / n  # non-finite grasps count as failures
        rows.append({
            **base, "post_opt": post_opt, "test_objects": len({it.object_id for it in test.items}),
            "test_items": len(test.items), "samples": n, "evaluated": m,
            **{k: float(s[k]) * share for k in RATE_KEYS}, **{k: float(s[k]) for k in METRIC_KEYS},
            "seconds_sample": seconds_sample,
            "seconds_post_opt": float(post_summary["seconds"]) if post_opt else 0.0,
            "seconds_metrics": seconds_metrics,
        })
        r = rows[-1]
        log.info("%s %s n=%s post_opt=%s: SR all6 %.1f%% any %.1f%%, Q1 %.3f, pen %.2f mm (max %.2f), H %.2f/%.2f",
                 hand.name, base["variant"], train_size, post_opt, 100 * r["sr_all6"], 100 * r["sr_any"],
                 r["q1_mean"], r["pen_mean_mm"], r["pen_max_mm"], r["h_mean"], r["h_std"])
    return rows, tables


# -- the stage -----------------------------------------------------------------------------------
def evaluate_synthesis(hand_dir: str | Path, seed_paths: Sequence[str | Path], object_dirs: Sequence[str | Path],
                       objects_index: str | Path, workdir: str | Path, cfg: dict[str, Any], seed: int, device: str,
                       out_results: str | Path, out_summary: str | Path, out_grasps: str | Path,
                       models_dir: str | Path,
                       out_learning_curve: Sequence[str | Path] | None = None) -> dict[str, Any]:
    """Train, sample, refine and measure one hand's grasp synthesis on the test split.

    ``cfg`` is the config slice ``{"evaluate": ..., "generate": {"model", "train", "post_opt"},
    "grasp": {"scene", "scales", "poses_per_scale", "max_dist_m", "metrics"}, "objects": {"sim"}}``.
    ``workdir`` is the work folder the metrics read the hand model (``assets/hands/<hand>/model``)
    and the objects (relative paths) from. With ``evaluate.train_sizes`` every variant is trained
    once per size on a nested subset of the training poses (:mod:`dexdata.evaluate.curve`), the
    rows carry ``train_size`` and ``out_learning_curve`` (CSV, PNG) receives the curve. Returns the
    JSON summary (also written to ``out_summary``).
    """
    t_start = time.perf_counter()
    params = EvalParams.from_config(cfg.get("evaluate", {}))
    gen_cfg, grasp_cfg = cfg["generate"], cfg["grasp"]
    model_cfg = {**gen_cfg.get("model", {}), "conditions": []}
    hand = HandGeometry.load(hand_dir, device)
    workdir, models_dir = Path(workdir), Path(models_dir)

    # split and training set
    splits = read_splits(objects_index)
    dirs = {Path(d).name: Path(d) for d in object_dirs}
    train_ids = {o for o in dirs if splits.get(o) == "train"}
    test_ids = sorted(o for o in dirs if splits.get(o) == "test")
    if not test_ids:
        raise EvaluationError(f"{objects_index}: none of the {len(dirs)} input objects is in the test split "
                              "(objects.test_fraction, or more objects)")
    table = read_training_grasps(seed_paths, hand.name, hand.joint_names, train_ids, params.train_on)
    if not table.num_rows:
        raise EvaluationError(f"no training poses for {hand.name}: the seed tables "
                              f"{', '.join(map(str, seed_paths)) or '(none given)'} have no "
                              f"{'kept' if params.train_on == 'kept' else 'successful'} grasp of a train-split object")
    train_objects = sorted(set(table.column("object_id").to_pylist()))
    leak = set(train_objects) & set(test_ids)
    if leak:  # read_training_grasps filters by split; this guards the guarantee
        raise EvaluationError(f"test objects {sorted(leak)} among the training poses")
    codec = PoseCodec(hand.lower, hand.upper, float(model_cfg.get("pos_scale_m", 0.2)))
    where = f"seed grasps of the train split ({', '.join(map(str, seed_paths))})"
    if params.train_sizes is None:
        subsets: dict[int | None, np.ndarray | None] = {None: None}
    else:
        if out_learning_curve is None or len(out_learning_curve) != 2:
            raise ValueError("evaluate.train_sizes is set: out_learning_curve must be the curve's (CSV, PNG) paths")
        try:
            subsets = dict(nested_subsets(table.num_rows, params.train_sizes,
                                          derive_seed(seed, "evaluate_subsets", hand.name), f"{hand.name} ({where})"))
        except ValueError as exc:
            raise EvaluationError(str(exc)) from exc

    # test items and their sample conditions
    items = held_out_items([dirs[o] for o in test_ids], grasp_cfg)
    if not items:
        raise EvaluationError(f"the test objects {test_ids} have no accepted item (stable pose at grasp.scales "
                              f"{list(grasp_cfg['scales'])}) in {', '.join(str(dirs[o]) for o in test_ids)}")
    n_per = params.samples_per_item
    test = _TestSet(items, _conditions(items, n_per), np.repeat(np.arange(len(items)), n_per), n_per,
                    grasp_cfg["scene"], object_rows([dirs[o] for o in test_ids], workdir, list(grasp_cfg["scales"])))
    metric_cfg = {"metrics": dict(grasp_cfg.get("metrics") or {}),
                  "objects": {"sim": dict((cfg.get("objects") or {}).get("sim") or {})}}
    post_cfg = {**gen_cfg.get("post_opt", {}), "max_dist_m": float(grasp_cfg.get("max_dist_m", 1.0))}
    if "steps" not in post_cfg or "batch_size" not in post_cfg:
        post_cfg = {"steps": 100, "batch_size": 1024, **post_cfg}

    results, grasp_tables, curves = [], [], {}
    train_cfg = {**gen_cfg.get("train", {}), "steps": params.steps}
    for train_size, subset in subsets.items():
        sub = table if subset is None else table.take(pa.array(subset))
        sub_objects = sorted(set(sub.column("object_id").to_pylist()))
        data = pose_set(sub, {o: dirs[o] for o in sub_objects}, codec, hand.device, where=where)
        size_cfg = {**train_cfg, "steps": params.train_steps(sub.num_rows, TrainParams.from_config(train_cfg).batch_size)}
        for variant in params.variants:
            name = model_name(variant, train_size)
            weights = variant_weights(size_cfg, variant)
            tparams = TrainParams.from_config({**size_cfg, "weights": weights})
            # the same initial weights, batches and z draws at every size and for every variant
            torch.manual_seed(derive_seed(seed, "evaluate_init", hand.name) % (2**63))
            model = DexSimple(model_spec(hand, model_cfg, data.points_objc_m.shape[1])).to(hand.device)
            t0 = time.perf_counter()
            history = train_dexsimple(model, hand, codec, data, tparams, derive_seed(seed, "evaluate_train", hand.name))
            seconds_train = time.perf_counter() - t0
            provenance = {"stage": "evaluate", "variant": variant, "dataset_rows": sub.num_rows,
                          "train_objects": sub_objects, "test_objects": test_ids, "data_sha256": data.digest(),
                          "model_config_sha256": config_hash(model_cfg), "train_config_sha256": config_hash(size_cfg),
                          "train_on": params.train_on, "seed": int(seed), "device": str(device),
                          "seconds": seconds_train}
            if train_size is not None:
                provenance["train_size"] = int(train_size)
            save_checkpoint(models_dir / f"{name}.pt", model, hand, codec, tparams, history, provenance)
            write_curves(history, models_dir / f"{name}_curves.csv", models_dir / f"{name}_curves.png",
                         f"DexSimple {hand.name} ({variant}): {sub.num_rows} poses, {tparams.steps} steps")
            curves[name] = str(models_dir / f"{name}_curves.csv")
            log.info("%s %s: trained on %d poses in %.1f s, loss %.4g -> %.4g", hand.name, name, sub.num_rows,
                     seconds_train, history[0]["loss"], history[-1]["loss"])
            base = {"hand": hand.name, "variant": variant, **({} if train_size is None else {"train_size": train_size}),
                    "w_sdf": float(weights["sdf"]), "w_dis": float(weights["dis"]), "train_objects": len(sub_objects),
                    "train_poses": sub.num_rows, "train_steps": tparams.steps,
                    "final_loss": float(history[-1]["loss"]), "seconds_train": seconds_train}
            rows, tables = _measure(Checkpoint(model, codec, {}), hand, test, dirs, workdir, metric_cfg, post_cfg,
                                    seed, base, train_size)
            results += rows
            grasp_tables += tables

    out = eval_schema.results_table(results)
    write_parquet(out_results, out)
    if grasp_tables:
        write_parquet(out_grasps, pa.concat_tables(grasp_tables))
    else:
        empty = grasp_schema.grasp_schema({hand.name: list(hand.joint_names)},
                                          _grasp_extra_fields(params.train_sizes and params.train_sizes[0])
                                          + METRIC_FIELDS).empty_table()
        write_parquet(out_grasps, empty)
    summary = {"hand": hand.name, "machine": describe(device), "device": str(device), "seed": int(seed),
               "train_on": params.train_on, "steps": params.steps, "samples_per_item": n_per,
               "variants": list(params.variants), "train_objects": train_objects, "test_objects": test_ids,
               "train_poses": table.num_rows, "test_items": len(items), "samples_per_variant": len(test.item_index),
               "seed_tables": [str(p) for p in seed_paths], "curves": curves,
               "post_opt_steps": int(post_cfg["steps"]), "seconds": time.perf_counter() - t_start, "rows": results}
    if params.epochs is not None:  # (each row's train_steps says what it trained)
        summary["epochs"] = float(params.epochs)
    if params.train_sizes is not None:
        csv_path, png_path = map(Path, out_learning_curve)
        write_learning_curve(results, csv_path, png_path,
                             f"DexSimple {hand.name}: {len(train_objects)} train objects, "
                             f"{len(test_ids)} test objects, "
                             f"{len(test.item_index)} samples per point")
        summary = {**summary, "train_sizes": list(params.train_sizes),
                   "learning_curve": [str(csv_path), str(png_path)]}
    write_json(out_summary, summary)
    return summary


# -- report --------------------------------------------------------------------------------------
def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The paper's table layout: one line per (hand, variant, post-opt), and per training-set size
    on a learning curve (a ``train size`` column after the variant)."""
    curve = any("train_size" in r for r in rows)
    size_head, size_rule = ("| train size ", "---:|") if curve else ("", "")
    lines = [f"| hand | variant {size_head}| post-opt | SR all 6 % | SR any % | Q1 | Q1 valid | pen mean mm "
             "| pen max mm | H mean | H std |", f"|---|---|{size_rule}---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        size = f" {r['train_size']} |" if curve else ""
        lines.append(f"| {r['hand']} | {r['variant']} |{size} {'yes' if r['post_opt'] else 'no'} | "
                     f"{100 * r['sr_all6']:.1f} | {100 * r['sr_any']:.1f} | {r['q1_mean']:.3f} | "
                     f"{r['q1_valid_mean']:.3f} | {r['pen_mean_mm']:.2f} | {r['pen_max_mm']:.2f} | "
                     f"{r['h_mean']:.2f} | {r['h_std']:.2f} |")
    return "\n".join(lines)


def write_report(summary_paths: Sequence[str | Path], out_csv: str | Path, out_md: str | Path) -> list[dict]:
    """Every hand's rows (from their JSON summaries) as one CSV and a Markdown report."""
    import json

    summaries = []
    for p in map(Path, summary_paths):
        if not p.is_file():
            raise EvaluationError(f"{p}: evaluation summary is missing")
        try:
            summaries.append(json.loads(p.read_text()))
        except json.JSONDecodeError as exc:
            raise EvaluationError(f"{p}: not valid JSON ({exc})") from exc
        if "rows" not in summaries[-1]:
            raise EvaluationError(f"{p}: not an evaluation summary (no 'rows')")
    rows = [r for s in summaries for r in s["rows"]]
    curve = [("train_size" in r) for r in rows]
    if any(curve) and not all(curve):
        raise EvaluationError(f"{', '.join(map(str, summary_paths))}: learning-curve summaries (evaluate.train_sizes) "
                              "and single-size ones cannot be merged into one table")
    fields = eval_schema.results_schema(any(curve))
    with atomic_path(out_csv) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[f.name for f in fields])
            w.writeheader()
            w.writerows(rows)
    parts = ["# Grasp synthesis on the test split", ""]
    for s in summaries:
        parts += [f"- **{s['hand']}**: {s['train_poses']} training poses ({len(s['train_objects'])} train objects, "
                  f"train_on {s['train_on']}), {s['steps']} steps; {s['test_items']} test items "
                  f"({len(s['test_objects'])} test objects: {', '.join(s['test_objects'])}) x "
                  f"{s['samples_per_item']} samples = {s['samples_per_variant']} grasps per row; E_post "
                  f"{s['post_opt_steps']} steps; {s['seconds']:.0f} s on {s['machine']}"]
    parts += ["", markdown_table(rows), ""]
    if any(curve):
        parts += ["## Learning curve (SR any / SR all 6 % against the training-set size)", "",
                  curve_markdown(rows), ""]
    with atomic_path(out_md) as tmp:
        tmp.write_text("\n".join(parts))
    return rows
