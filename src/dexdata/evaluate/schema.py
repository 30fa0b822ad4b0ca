"""Arrow schema of the evaluation table: one row per (hand, variant, post_opt).

The metric columns are :func:`dexdata.metrics.grasps.evaluate_grasps`' per-hand summary keys
(DexGraspNet's benchmark; see that module for each definition), measured on every sampled grasp of
the test split. Grasps whose refinement became non-finite cannot be simulated: they count as
failures in ``sr_*`` / ``sim_*`` and are left out of the other means (``evaluated`` < ``samples``).

With a learning curve (``evaluate.train_sizes``) a row is one (hand, variant, post_opt, train_size)
and the table is :data:`CURVE_RESULTS` (version 1.1: the 1.0 columns and ``train_size``); without
one the table stays :data:`RESULTS` (1.0), as before the curve existed.
"""

from __future__ import annotations

import pyarrow as pa

from dexdata.tables import column, to_table, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"
CURVE_SCHEMA_VERSION = "1.1"  # 1.1: train_size (a learning curve's rows)

VARIANTS = ("full", "no_sdf", "no_dis")

RESULT_FIELDS = [
    column("hand", pa.string(), "", "hand name"),
    column("variant", pa.string(), "", "full | no_sdf (SDF loss weight 0) | no_dis (contact distance loss weight 0)"),
    column("post_opt", pa.bool_(), "", "the samples after E_post (generate.post_opt), or as sampled"),
    column("w_sdf", pa.float64(), "", "SDF loss weight the variant was trained with"),
    column("w_dis", pa.float64(), "", "contact distance loss weight the variant was trained with"),
    column("train_objects", pa.int32(), "", "train-split objects with training poses"),
    column("train_poses", pa.int32(), "", "training poses (seed grasps of train-split objects)"),
    column("train_steps", pa.int32(), "", "Adam steps"),
    column("final_loss", pa.float64(), "", "weighted training loss at the last step"),
    column("test_objects", pa.int32(), "", "test-split objects with at least one test item"),
    column("test_items", pa.int32(), "", "test (object, scale, stable pose) items"),
    column("samples", pa.int32(), "", "grasps sampled (test_items x samples_per_item)"),
    column("evaluated", pa.int32(), "", "grasps with a finite pose, measured"),
    column("sr_all6", pa.float64(), "", "success rate: held in all six directions and penetration < 5 mm (DexGraspNet)"),
    column("sr_any", pa.float64(), "", "success rate: held in at least one direction and penetration < 5 mm (Dex1B)"),
    column("sim_all6", pa.float64(), "", "held in all six directions (no penetration limit)"),
    column("sim_any", pa.float64(), "", "held in at least one direction (no penetration limit)"),
    column("q1_mean", pa.float64(), "", "mean Q1"),
    column("q1_valid_mean", pa.float64(), "", "mean Q1 with Q1 = 0 where penetration >= 5 mm (UGG's valid Q1)"),
    column("pen_mean_mm", pa.float64(), "mm", "mean over grasps of the maximal penetration depth"),
    column("pen_max_mm", pa.float64(), "mm", "largest maximal penetration depth of any grasp"),
    column("pen_ok_rate", pa.float64(), "", "share of grasps with maximal penetration < 5 mm"),
    column("h_mean", pa.float64(), "nat", "joint entropy (10,000 bins), mean over actuated joints"),
    column("h_std", pa.float64(), "nat", "joint entropy (10,000 bins), standard deviation over actuated joints"),
    column("h_mean_100", pa.float64(), "nat", "joint entropy (100 bins), mean over actuated joints"),
    column("h_std_100", pa.float64(), "nat", "joint entropy (100 bins), standard deviation over actuated joints"),
    column("seconds_train", pa.float64(), "s", "training wall time of the variant"),
    column("seconds_sample", pa.float64(), "s", "sampling wall time"),
    column("seconds_post_opt", pa.float64(), "s", "E_post wall time (0 for post_opt false)"),
    column("seconds_metrics", pa.float64(), "s", "metric wall time (SAPIEN test, Q1, penetration, entropy)"),
]

RESULTS = pa.schema(RESULT_FIELDS, metadata={"dexdata.schema": "synthesis_results",
                                             "dexdata.schema_version": SCHEMA_VERSION})

TRAIN_SIZE_FIELD = column("train_size", pa.int32(), "",
                          "training poses of the row's model: a nested random subset of the train split's poses")
CURVE_RESULT_FIELDS = RESULT_FIELDS[:3] + [TRAIN_SIZE_FIELD] + RESULT_FIELDS[3:]
CURVE_RESULTS = pa.schema(CURVE_RESULT_FIELDS, metadata={"dexdata.schema": "synthesis_results",
                                                         "dexdata.schema_version": CURVE_SCHEMA_VERSION})

# extra columns of the per-grasp table (grasp schema + these + the metric columns)
GRASP_EXTRA_FIELDS = [
    column("variant", pa.string(), "", "model variant that sampled the grasp"),
    column("post_opt", pa.bool_(), "", "after E_post (true) or as sampled (false)"),
]
CURVE_GRASP_EXTRA_FIELDS = GRASP_EXTRA_FIELDS + [TRAIN_SIZE_FIELD]  # a learning curve's grasps


def results_schema(curve: bool) -> pa.Schema:
    """:data:`CURVE_RESULTS` for a learning curve's rows, else :data:`RESULTS`."""
    return CURVE_RESULTS if curve else RESULTS


def results_table(rows: list[dict]) -> pa.Table:
    """The rows as a validated table (raises naming every problem); rows with ``train_size`` are a
    learning curve's (:data:`CURVE_RESULTS`)."""
    return to_table(rows, results_schema(bool(rows) and "train_size" in rows[0]))
