"""The whole workflow on the mujoco backend (issue #14): `snakemake --cores 2` on config/ci.yaml
with `simulate.backend: mujoco` and enough seed grasps that some lift (the overlay of
test_generate.py: a procedural box and cylinder, a mesh-folder can, the inspire hand, one round,
two articulated objects), through the real Snakemake DAG: every physics job of the DAG (stable
poses, the seed grasp test, the lift and articulation filters, the round's simulation) runs on
MuJoCo, and the release verifies with demonstrations in it."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest
import yaml
from dexdata.physics.types import FAILURE_REASONS
from test_generate import CI, TARGETS, _meshes, _overlay, _release, _run

pytest.importorskip("mujoco")

FAST_MUJOCO = {"substeps": 16, "solref": [0.00125, 2.0], "impratio": 1.0}  # the first calibration: cheaper


def test_a_mujoco_build_publishes_a_verified_release_with_demonstrations(tmp_path, dag_kernel_cache):
    _meshes(tmp_path)
    overlay = _overlay(tmp_path, "mujoco.yaml", kernel_cache=dag_kernel_cache, rounds=1)
    cfg = yaml.safe_load(overlay.read_text())
    # require [mujoco]: the same decisions (mujoco alone), and every engine's label in the tables;
    # simulate.mujoco: the first calibration's 16 substeps (half the default's cost), through the config
    cfg.setdefault("simulate", {}).update(backend="mujoco", require=["mujoco"], mujoco=FAST_MUJOCO)
    overlay.write_text(yaml.safe_dump(cfg))
    _run([CI, overlay], tmp_path, TARGETS)

    from dexdata.release import release_info, verify_release

    rel = _release(tmp_path)
    assert verify_release(rel) == []
    info = release_info(rel)
    work = tmp_path / "work"
    r1 = pq.read_table(work / "generate" / "inspire" / "round-1" / "dataset.parquet")
    assert info["counts"]["by_task_hand"]["lift/inspire"] == r1.num_rows > 0, "MuJoCo kept no lift"
    assert "articulation/inspire" in info["counts"]["by_task_hand"]
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert manifest["config"]["simulate"]["backend"] == "mujoco"
    # the lift filter's table: every trajectory labelled, by MuJoCo's rollouts (MuJoCo-specific
    # detail: its steps are SimParams steps, its failure reasons the task's)
    shards = sorted((work / "simulate" / "inspire").glob("shard-*.parquet"))
    reasons = [r for f in shards for r in pq.read_table(f).column("failure_reason").to_pylist()]
    # simulate.mujoco reached the engine: recorded in every lift table
    options = json.loads(pq.read_schema(shards[0]).metadata[b"dexdata.engine_options"])
    assert options["mujoco"]["mujoco"]["substeps"] == 16
    assert reasons and set(reasons) <= set(FAILURE_REASONS) and "ok" in reasons
    from dexdata import load_release

    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    assert len(frame) == r1.num_rows and all(list(e) == ["mujoco"] for e in frame["engines"])
    assert all(list(s) == [True] for s in frame["engine_success"])  # a released demonstration: mujoco said success
    assert all(h[0] > 0.3 for h in frame["engine_lift_height_m"])
