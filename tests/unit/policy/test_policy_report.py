"""dexdata.policy.report: episodes files -> results table, Markdown, scaling figure."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from dexdata.io import write_parquet
from dexdata.policy.report import RUN_META, read_results, write_results
from dexdata.policy.schema import EPISODE_SCHEMA, RESULT_SCHEMA, to_table


def _episodes(path, policy, fraction, demos, outcomes):
    """An episodes file of one run: ``outcomes`` split -> successes of its episodes."""
    base = {"task": "lift", "hand": "inspire", "policy": policy, "fraction": fraction, "train_demos": demos}
    rows = [{**base, "split": s, "episode": i, "seed": 100 + i, "demo_id": f"d{i}", "steps": 10, "success": ok,
             "failure_reason": "ok" if ok else "dropped",
             "wall_s": 0.5} for s, oks in outcomes.items() for i, ok in enumerate(oks)]
    table = to_table(rows, EPISODE_SCHEMA)
    run = {**base, "splits": list(outcomes), "release_sha256": "c0" * 32, "train_steps": 5, "final_loss": 0.25,
           "train_s": 1.5}
    write_parquet(path, table.replace_schema_metadata({**table.schema.metadata, RUN_META: json.dumps(run)}))
    return path


def test_results_table_markdown_and_scaling(tmp_path):
    files = [
        _episodes(tmp_path / "a.parquet", "bc_pointnet", 1.0, 10, {"train": [True, False], "test_unseen": []}),
        _episodes(tmp_path / "b.parquet", "dexsimple", 1.0, 10, {"train": [True, True], "test_unseen": []}),
        _episodes(tmp_path / "c.parquet", "dexsimple", 0.1, 1, {"train": [False, False], "test_unseen": []}),
    ]
    rows = write_results(files, tmp_path / "r.parquet", tmp_path / "r.md", tmp_path / "s.png")
    assert pq.read_schema(tmp_path / "r.parquet").names == RESULT_SCHEMA.names
    got = {(r["policy"], r["fraction"], r["split"]): (r["successes"], r["episodes"], r["success_rate"])
           for r in read_results(tmp_path / "r.parquet")}
    assert got == {("bc_pointnet", 1.0, "train"): (1, 2, 0.5), ("bc_pointnet", 1.0, "test_unseen"): (0, 0, None),
                   ("dexsimple", 1.0, "train"): (2, 2, 1.0), ("dexsimple", 1.0, "test_unseen"): (0, 0, None),
                   ("dexsimple", 0.1, "train"): (0, 2, 0.0), ("dexsimple", 0.1, "test_unseen"): (0, 0, None)}
    assert len(rows) == 6
    md = (tmp_path / "r.md").read_text()
    assert "| lift | inspire | bc_pointnet | 10 | 50.0 (1/2) | n/a (0/0) |" in md
    assert "| lift | inspire | dexsimple | train | 0.0 (n=1) | 100.0 (n=10) |" in md
    assert "bc_pointnet | train" not in md  # one training size: no scaling row
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_a_file_without_the_run_metadata_is_named(tmp_path):
    table = to_table([], EPISODE_SCHEMA)
    write_parquet(tmp_path / "plain.parquet", table)
    with pytest.raises(ValueError, match=r"plain\.parquet: not a benchmark episodes file"):
        write_results([tmp_path / "plain.parquet"], tmp_path / "r.parquet", tmp_path / "r.md", tmp_path / "s.png")
    with pytest.raises(FileNotFoundError, match="gone.parquet: benchmark episodes are missing"):
        write_results([tmp_path / "gone.parquet"], tmp_path / "r.parquet", tmp_path / "r.md", tmp_path / "s.png")
