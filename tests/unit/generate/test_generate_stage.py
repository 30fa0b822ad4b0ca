"""Pure parts of the generate stage: proposal counts, rebalancing, demo ids, the dataset schema."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from dexdata.generate import schema as gen_schema
from dexdata.generate.stage import num_proposals, rebalance


def test_num_proposals_is_pi_times_the_dataset_capped():
    assert num_proposals(7, {"scaling_ratio": 10, "max_proposals": None}) == 70
    assert num_proposals(7, {"scaling_ratio": 10, "max_proposals": 24}) == 24
    assert num_proposals(3, {"scaling_ratio": 2.5}) == 8
    assert num_proposals(0, {"scaling_ratio": 10}) == 0


def _rows(items):
    return [{"object_id": o, "scale_m": 0.08, "pose_id": 0, "grasp_id": i} for i, o in enumerate(items)]


def test_rebalance_caps_items_and_never_drops_earlier_rows():
    previous = pa.Table.from_pylist(_rows(["a", "a", "a", "b"]))
    new = _rows(["a"] * 5 + ["b"] * 2 + ["c"] * 6)
    kept = rebalance(new, previous, 4, np.random.default_rng(0))
    by = {}
    for r in kept:
        by[r["object_id"]] = by.get(r["object_id"], 0) + 1
    assert by == {"a": 1, "b": 2, "c": 4}  # a had 3 (room 1), b had 1 (room 3), c had 0 (room 4)
    assert kept == sorted(kept, key=lambda r: new.index(r))  # input order kept
    again = rebalance(new, previous, 4, np.random.default_rng(0))
    assert again == kept  # seeded
    assert rebalance(new, previous, None, np.random.default_rng(0)) == new


def test_dataset_schema_and_demo_ids():
    s = gen_schema.dataset_schema("inspire", ["j1", "j2"], ["x", "y", "z", "a", "b", "c", "j1", "j2"], 4)
    assert s.field("frames").type == pa.list_(pa.list_(pa.float32(), 8), 4)
    assert {"demo_id", "round", "source", "point_index", "lift_height_m"} <= set(s.names)
    ids = gen_schema.demo_ids({"hand": ["inspire"], "object_id": ["o"], "scale_m": [0.08], "pose_id": [1],
                              "grasp_id": [1_000_003]})
    assert ids == ["inspire/o/0.08/1/1000003"]


def test_engine_label_columns_only_with_require():
    """simulate.require: the round dataset carries the lift engine labels (schema 1.1); without it
    the 1.0 layout is unchanged."""
    from dexdata.generate.stage import _engine_labels
    from dexdata.sim.schema import LIFT_ENGINE_COLUMNS

    frames = ["x", "y", "z", "a", "b", "c", "j1"]
    plain = gen_schema.dataset_schema("inspire", ["j1"], frames, 4)
    labelled = gen_schema.dataset_schema("inspire", ["j1"], frames, 4, engine_labels=True)
    assert plain.metadata[b"dexdata.schema_version"] == b"1.0" and not set(LIFT_ENGINE_COLUMNS) & set(plain.names)
    assert labelled.metadata[b"dexdata.schema_version"] == b"1.1"
    assert labelled.names == plain.names + list(LIFT_ENGINE_COLUMNS)
    with_labels = pa.table({c: [[]] for c in LIFT_ENGINE_COLUMNS})
    assert _engine_labels([with_labels, with_labels], "x") and not _engine_labels([pa.table({"a": [1]})], "x")
    with pytest.raises(ValueError, match="some simulate tables have the engine label columns"):
        _engine_labels([with_labels, pa.table({"a": [1]})], "round-1/dataset.parquet")
