"""Arrow schemas of what the benchmark writes: one row per closed-loop episode
(``benchmark/<task>/<hand>/<policy>/data-<fraction>/episodes.parquet``) and the results table
(``benchmark/results.parquet``), one row per task, hand, policy, training fraction and split."""

from __future__ import annotations

import pyarrow as pa

from dexdata.tables import column, table_schema, to_table, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"

RUN_FIELDS = [
    column("task", pa.string(), "", "lift | articulation"),
    column("hand", pa.string(), "", "hand name"),
    column("policy", pa.string(), "", "bc_pointnet | dexsimple"),
    column("fraction", pa.float64(), "", "share of the release's training demonstrations trained on"),
    column("train_demos", pa.int32(), "", "training demonstrations used (at least 1)"),
    column("split", pa.string(), "", "train | test_seen | test_unseen (dexdata.envs)"),
]

EPISODE_FIELDS = RUN_FIELDS + [
    column("episode", pa.int32(), "", "episode index within the split"),
    column("seed", pa.int64(), "", "the env's reset seed (derive_seed of the benchmark seed and the episode)"),
    column("demo_id", pa.string(), "", "the demonstration whose scene the env reset to (its seed's pick)"),
    column("steps", pa.int32(), "", "control steps until the episode ended"),
    column("success", pa.bool_(), "", "the env's success at the last step (the filter's rule)"),
    column("failure_reason", pa.string(), "", "the env's verdict reason at the last step (ok on success)"),
    column("wall_s", pa.float64(), "s", "wall time of the episode (policy and physics)"),
]

RESULT_FIELDS = RUN_FIELDS + [
    column("episodes", pa.int32(), "", "closed-loop episodes"),
    column("successes", pa.int32(), "", "successful episodes"),
    column("success_rate", pa.float64(), "", "successes / episodes (null with no episode)", nullable=True),
    column("release_sha256", pa.string(), "", "content digest of the release trained and evaluated on"),
    column("train_steps", pa.int32(), "", "optimiser steps"),
    column("final_loss", pa.float64(), "", "training loss at the last step"),
    column("train_s", pa.float64(), "s", "wall time of the training"),
    column("eval_s", pa.float64(), "s", "wall time of the split's episodes"),
]

EPISODE_SCHEMA = table_schema("benchmark_episodes", SCHEMA_VERSION, EPISODE_FIELDS)
RESULT_SCHEMA = table_schema("benchmark_results", SCHEMA_VERSION, RESULT_FIELDS)
