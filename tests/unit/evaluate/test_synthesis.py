"""The synthesis evaluation end to end on real components: the inspire hand built from its
description, two procedural objects through the asset stage (box = train, cylinder = test), seed
grasps from the real seed optimiser, a small DexSimple trained a few steps per variant, E_post and
the real metrics (SAPIEN six-direction test, Q1, penetration, entropy) on a handful of grasps."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from dexdata import paths
from dexdata.evaluate import config_slice, schema as eval_schema
from dexdata.evaluate.stage import (EvalParams, EvaluationError, evaluate_synthesis, read_splits,
                                        variant_weights, write_report)

HAND = "inspire"
TRAIN, TEST = "t-box-0000", "t-cylinder-0001"
SMALL_MODEL = {"pointnet_layers": [3, 16, 32, 64, 32], "cvae_layers": [32, 64, 32], "latent_dim": 8,
               "global_points": 64, "pos_scale_m": 0.2}


def _cfg() -> dict:
    from dexdata.config import load_config

    cfg = load_config()
    cfg["evaluate"].update(steps=15, samples_per_item=4)
    cfg["generate"]["model"] = SMALL_MODEL
    cfg["generate"]["train"].update(batch_size=8, log_every=0)
    cfg["generate"]["post_opt"].update(steps=40)
    cfg["grasp"].update(scales=[0.08], poses_per_scale=1)
    return config_slice(cfg)


@pytest.fixture(scope="module")
def work(tmp_path_factory, object_assets, hand_assets):
    """A work folder: the two objects, the hand, an index with box = train and cylinder = test, and
    a seed shard of both objects from the seed optimiser (energy thresholds relaxed: few steps)."""
    from dexdata.config import load_config
    from dexdata.seed.stage import run_seed_shard
    from dexdata.kernels_setup import init_warp

    src = object_assets()
    work = tmp_path_factory.mktemp("eval-work")
    init_warp(work / "warp")
    for oid in (TRAIN, TEST):
        shutil.copytree(paths.work_path(src, paths.OBJECT_DIR, object_id=oid),
                        paths.work_path(work, paths.OBJECT_DIR, object_id=oid))
    shutil.copytree(hand_assets(HAND), paths.work_path(work, paths.HAND_DIR, hand=HAND))
    index = pq.read_table(paths.work_path(src, paths.OBJECTS_INDEX))
    split = pa.array(["test" if o == TEST else "train" for o in index.column("object_id").to_pylist()])
    index = index.set_column(index.schema.get_field_index("split"), index.schema.field("split"), split)
    pq.write_table(index, paths.work_path(work, paths.OBJECTS_INDEX))
    grasp = {**load_config()["grasp"], "scales": [0.08], "grasps_per_item": 6, "steps": 60,
             "keep": {"max_e_fc": 10.0, "max_e_dis": 1.0, "max_e_sdf": 0.05}}
    dirs = [paths.work_path(work, paths.OBJECT_DIR, object_id=o) for o in (TRAIN, TEST)]
    seed_path = paths.work_path(work, paths.SEED_SHARD, hand=HAND, shard=paths.shard_name(0))
    run_seed_shard(paths.work_path(work, paths.HAND_DIR, hand=HAND), dirs, grasp, 0, "cpu", seed_path, work,
                   evaluate=False)
    return work, dirs, seed_path


def _run(work, dirs, seeds, index=None, cfg=None, out="out"):
    out = work / out
    return evaluate_synthesis(paths.work_path(work, paths.HAND_DIR, hand=HAND), seeds, dirs,
                              index or paths.work_path(work, paths.OBJECTS_INDEX), work, cfg or _cfg(), 0, "cpu",
                              out / "results.parquet", out / "results.json", out / "grasps.parquet",
                              out / "models")


@pytest.fixture(scope="module")
def evaluated(work):
    work_dir, dirs, seed_path = work
    seed = pq.read_table(seed_path)
    assert set(seed.column("object_id").to_pylist()) == {TRAIN, TEST}  # the filter has something to drop
    summary = _run(work_dir, dirs, [seed_path])
    return work_dir / "out", summary


def test_table_has_every_variant_with_and_without_post_opt(evaluated):
    out, summary = evaluated
    table = pq.read_table(out / "results.parquet")
    assert not eval_schema.validate_table(table, eval_schema.RESULTS)
    keys = sorted(zip(table.column("variant").to_pylist(), table.column("post_opt").to_pylist()))
    assert keys == sorted((v, p) for v in ("full", "no_sdf", "no_dis") for p in (False, True))
    for r in table.to_pylist():
        assert r["samples"] == 4 and r["evaluated"] == 4 and r["test_items"] == 1
        assert 0.0 <= r["sr_all6"] <= r["sr_any"] <= 1.0 and r["sr_any"] <= r["sim_any"]
        assert r["h_mean"] >= 0.0 and r["q1_mean"] >= 0.0 and r["pen_max_mm"] >= r["pen_mean_mm"] >= 0.0
    grasps = pq.read_table(out / "grasps.parquet")
    assert grasps.num_rows == 6 * 4
    assert grasps.column("sim_success_any").null_count == 0  # every grasp went through SAPIEN
    assert json.loads((out / "results.json").read_text())["rows"] == summary["rows"]


def test_post_optimisation_lowers_penetration(evaluated):
    _, summary = evaluated
    by = {(r["variant"], r["post_opt"]): r for r in summary["rows"]}
    for v in ("full", "no_sdf", "no_dis"):
        assert by[(v, True)]["pen_mean_mm"] < by[(v, False)]["pen_mean_mm"], v
        assert by[(v, True)]["seconds_post_opt"] > 0.0 and by[(v, False)]["seconds_post_opt"] == 0.0


def test_ablations_switch_their_loss_off(evaluated):
    from dexdata.grasp.hand import HandGeometry
    from dexdata.model.train import load_checkpoint

    out, summary = evaluated
    hand = HandGeometry.load(Path(summary["seed_tables"][0]).parents[2] / "assets" / "hands" / HAND)
    curves = {}
    for v in ("full", "no_sdf", "no_dis"):
        ckpt = load_checkpoint(out / "models" / f"{v}.pt", hand)
        assert ckpt.model is not None and ckpt.model.spec.conditions == ()
        assert ckpt.meta["provenance"]["variant"] == v and ckpt.meta["train"]["steps"] == 15
        w = ckpt.meta["train"]["weights"]
        assert (w["sdf"] == 0.0) == (v == "no_sdf") and (w["dis"] == 0.0) == (v == "no_dis")
        with open(out / "models" / f"{v}_curves.csv") as f:
            curves[v] = list(csv.DictReader(f))
        assert len(curves[v]) == 15 and (out / "models" / f"{v}_curves.png").stat().st_size > 0
    assert all(float(r["sdf"]) == 0.0 for r in curves["no_sdf"])
    assert all(float(r["dis"]) == 0.0 for r in curves["no_dis"])
    assert any(float(r["dis"]) > 0.0 for r in curves["full"])
    # same initial weights and batches: the first step's reconstruction is the same in every variant
    assert len({curves[v][0]["recon"] for v in curves}) == 1
    by = {(r["variant"], r["post_opt"]): r for r in summary["rows"]}
    assert by[("no_sdf", False)]["w_sdf"] == 0.0 and by[("full", False)]["w_sdf"] > 0.0


def test_test_objects_are_disjoint_from_training_objects(evaluated, work):
    out, summary = evaluated
    _, _, seed_path = work
    assert summary["train_objects"] == [TRAIN] and summary["test_objects"] == [TEST]
    seed = pq.read_table(seed_path)
    n_train = int(pc.sum(pc.equal(seed.column("object_id"), TRAIN)).as_py())
    assert summary["train_poses"] == n_train < seed.num_rows
    assert set(pq.read_table(out / "grasps.parquet").column("object_id").to_pylist()) == {TEST}


def test_report_merges_the_rows(evaluated, tmp_path):
    out, summary = evaluated
    rows = write_report([out / "results.json"], tmp_path / "r.csv", tmp_path / "r.md")
    assert len(rows) == 6
    with open(tmp_path / "r.csv") as f:
        assert len(list(csv.DictReader(f))) == 6
    md = (tmp_path / "r.md").read_text()
    assert "| inspire | no_sdf | yes |" in md and summary["machine"] in md
    with pytest.raises(EvaluationError, match="missing.json"):
        write_report([tmp_path / "missing.json"], tmp_path / "x.csv", tmp_path / "x.md")


def test_bad_inputs_name_the_file(work, tmp_path):
    work_dir, dirs, seed_path = work
    missing = tmp_path / "nope.parquet"
    with pytest.raises(EvaluationError, match="nope.parquet: seed grasp table is missing"):
        _run(work_dir, dirs, [missing], out=str(tmp_path / "o1"))
    garbage = tmp_path / "garbage.parquet"
    garbage.write_text("not parquet")
    with pytest.raises(EvaluationError, match="garbage.parquet: not a readable Parquet"):
        _run(work_dir, dirs, [garbage], out=str(tmp_path / "o2"))
    index = pq.read_table(paths.work_path(work_dir, paths.OBJECTS_INDEX))
    no_split = tmp_path / "no_split.parquet"
    pq.write_table(index.drop_columns(["split"]), no_split)
    with pytest.raises(EvaluationError, match="no_split.parquet: the objects index lacks"):
        _run(work_dir, dirs, [seed_path], index=no_split, out=str(tmp_path / "o3"))
    all_train = tmp_path / "all_train.parquet"
    pq.write_table(index.set_column(index.schema.get_field_index("split"), "split",
                                    pa.array(["train"] * index.num_rows)), all_train)
    with pytest.raises(EvaluationError, match="all_train.parquet: none of the 2 input objects is in the test split"):
        _run(work_dir, dirs, [seed_path], index=all_train, out=str(tmp_path / "o4"))
    only_test = seed_path.parent / "only_test.parquet"
    seed = pq.read_table(seed_path)
    pq.write_table(seed.filter(pc.equal(seed.column("object_id"), TEST)), only_test)
    with pytest.raises(EvaluationError, match="only_test.parquet have no kept grasp of a train-split object"):
        _run(work_dir, dirs, [only_test], out=str(tmp_path / "o5"))
    with pytest.raises(EvaluationError, match="no 'sim_success_any' column"):
        cfg = _cfg()
        cfg["evaluate"]["train_on"] = "success"
        _run(work_dir, dirs, [seed_path], cfg=cfg, out=str(tmp_path / "o6"))


def test_params_and_weights():
    assert EvalParams.from_config({"hands": ["shadow"], "ablations": ["no_dis"]}).variants == ("full", "no_dis")
    with pytest.raises(ValueError, match="evaluate.ablations: unknown"):
        EvalParams.from_config({"ablations": ["no_kl"]})
    with pytest.raises(ValueError, match="evaluate: unknown keys"):
        EvalParams.from_config({"stpes": 3})
    w = variant_weights({"weights": {"sdf": 0.5}}, "no_dis")
    assert w["sdf"] == 0.5 and w["dis"] == 0.0 and w["recon"] == 1.0


def test_read_splits_of_the_index(work):
    work_dir, _, _ = work
    assert read_splits(paths.work_path(work_dir, paths.OBJECTS_INDEX)) == {TRAIN: "train", TEST: "test"}
    with pytest.raises(EvaluationError, match="objects index is missing"):
        read_splits(work_dir / "nothing.parquet")


def _curve_cfg(sizes):
    cfg = _cfg()
    cfg["evaluate"].update(ablations=[], train_sizes=list(sizes))
    return cfg


def _run_curve(work_dir, dirs, seeds, sizes, out):
    out = work_dir / out
    return out, evaluate_synthesis(paths.work_path(work_dir, paths.HAND_DIR, hand=HAND), seeds, dirs,
                                   paths.work_path(work_dir, paths.OBJECTS_INDEX), work_dir, _curve_cfg(sizes), 0,
                                   "cpu", out / "results.parquet", out / "results.json", out / "grasps.parquet",
                                   out / "models", out_learning_curve=[out / "curve.csv", out / "curve.png"])


def test_learning_curve_trains_once_per_size_on_nested_subsets(work, evaluated, tmp_path):
    from dexdata.grasp.hand import HandGeometry
    from dexdata.model.train import load_checkpoint

    work_dir, dirs, seed_path = work
    _, single = evaluated
    n_all = single["train_poses"]
    assert n_all >= 3  # the fixture's box keeps enough seed grasps for two sizes
    out, summary = _run_curve(work_dir, dirs, [seed_path], [2, n_all], "curve")
    table = pq.read_table(out / "results.parquet")
    assert not eval_schema.validate_table(table, eval_schema.CURVE_RESULTS)
    assert table.schema.metadata[b"dexdata.schema_version"] == b"1.1"
    rows = table.to_pylist()
    assert sorted((r["train_size"], r["post_opt"]) for r in rows) == [(2, False), (2, True), (n_all, False),
                                                                      (n_all, True)]
    assert all(r["train_poses"] == r["train_size"] and r["variant"] == "full" for r in rows)
    # the largest size is every pose: the same model (same initial weights, batches, z and E_post
    # draws) as the evaluation without a curve, so the same loss and the same samples
    by_single = {r["post_opt"]: r for r in single["rows"] if r["variant"] == "full"}
    for r in rows:
        if r["train_size"] == n_all:
            assert r["final_loss"] == pytest.approx(by_single[r["post_opt"]]["final_loss"], rel=1e-9)
            assert r["pen_mean_mm"] == pytest.approx(by_single[r["post_opt"]]["pen_mean_mm"], rel=1e-9)
    small = [r for r in rows if r["train_size"] == 2]
    assert small[0]["final_loss"] != pytest.approx(by_single[False]["final_loss"], rel=1e-9)
    grasps = pq.read_table(out / "grasps.parquet")
    assert sorted(set(grasps.column("train_size").to_pylist())) == [2, n_all]
    assert grasps.num_rows == 2 * 2 * 4  # sizes x post_opt x samples
    hand = HandGeometry.load(paths.work_path(work_dir, paths.HAND_DIR, hand=HAND))
    ckpt = load_checkpoint(out / "models" / "full_n2.pt", hand)
    assert ckpt.meta["provenance"]["train_size"] == 2 and ckpt.meta["provenance"]["dataset_rows"] == 2
    assert (out / "models" / f"full_n{n_all}_curves.csv").is_file()
    with open(out / "curve.csv") as f:
        curve = list(csv.DictReader(f))
    assert [(int(r["train_size"]), r["post_opt"]) for r in curve] == [(2, "False"), (n_all, "False"), (2, "True"),
                                                                      (n_all, "True")]
    assert (out / "curve.png").stat().st_size > 0
    assert summary["train_sizes"] == [2, n_all] and summary["learning_curve"][0].endswith("curve.csv")
    report = write_report([out / "results.json"], tmp_path / "r.csv", tmp_path / "r.md")
    assert len(report) == 4
    md = (tmp_path / "r.md").read_text()
    assert "| inspire | full | 2 | no |" in md and "## Learning curve" in md
    with open(tmp_path / "r.csv") as f:
        assert "train_size" in next(csv.reader(f))
    with pytest.raises(EvaluationError, match="cannot be merged"):
        write_report([out / "results.json", evaluated[0] / "results.json"], tmp_path / "m.csv", tmp_path / "m.md")


def test_learning_curve_sizes_are_checked(work):
    work_dir, dirs, seed_path = work
    with pytest.raises(EvaluationError, match=r"train_sizes: 999 is more than the \d+ training poses of inspire"):
        _run_curve(work_dir, dirs, [seed_path], [1, 999], "curve-big")
    with pytest.raises(ValueError, match="strictly increasing"):
        EvalParams.from_config({"train_sizes": [30, 10]})
    assert EvalParams.from_config({"train_sizes": None}).train_sizes is None
    assert EvalParams.from_config({"train_sizes": [5, 9]}).train_sizes == (5, 9)
    assert "train_sizes" not in _cfg()["evaluate"]  # absent: the slice of before the curve existed


def test_epochs_give_each_curve_size_a_budget_that_grows_with_its_poses(work):
    """evaluate.epochs: a size trains max(steps, ceil(epochs x poses / batch_size)) steps (the fixture:
    15 steps, batches of 8): 56 passes keep 2 poses at the 15-step floor and give the largest set more."""
    work_dir, dirs, seed_path = work
    cfg = _curve_cfg([2, 3])
    cfg["evaluate"]["epochs"] = 56
    out = work_dir / "curve-epochs"
    summary = evaluate_synthesis(paths.work_path(work_dir, paths.HAND_DIR, hand=HAND), [seed_path], dirs,
                                 paths.work_path(work_dir, paths.OBJECTS_INDEX), work_dir, cfg, 0, "cpu",
                                 out / "results.parquet", out / "results.json", out / "grasps.parquet", out / "models",
                                 out_learning_curve=[out / "curve.csv", out / "curve.png"])
    steps = {(r["train_size"], r["post_opt"]): r["train_steps"] for r in pq.read_table(out / "results.parquet").to_pylist()}
    assert steps == {(2, False): 15, (2, True): 15, (3, False): 21, (3, True): 21}, steps
    assert summary["epochs"] == 56.0
    params = EvalParams.from_config({"epochs": 56, "steps": 15})
    assert [params.train_steps(n, 8) for n in (2, 3, 100)] == [15, 21, 700]
    assert EvalParams.from_config({"steps": 15}).train_steps(100, 8) == 15  # null: the fixed budget
    for bad in (0, -2.0, float("nan")):
        with pytest.raises(ValueError, match="evaluate.epochs"):
            EvalParams.from_config({"epochs": bad})


def test_a_spelled_out_null_plans_the_same_evaluation_as_an_absent_key():
    from dexdata.config import load_config

    cfg = load_config()
    absent = config_slice(cfg)
    cfg["evaluate"].update(train_sizes=None, epochs=None)
    assert config_slice(cfg) == absent and "epochs" not in absent["evaluate"]
    cfg["evaluate"]["epochs"] = 20
    assert config_slice(cfg)["evaluate"]["epochs"] == 20
