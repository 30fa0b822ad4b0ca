"""The real Snakemake DAG, through its Python API: the plan, a real run, and stale-only reruns."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import trimesh
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import (
    ConfigSettings,
    DAGSettings,
    ExecutionSettings,
    OutputSettings,
    ResourceSettings,
)

REPO = Path(__file__).resolve().parents[2]


def _run(configfiles, targets=("assets",), dryrun=False, workdir=None):
    """Run (or dry-run) the workflow; returns nothing, raises on failure."""
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=dryrun)) as api:
        wf = api.workflow(
            resource_settings=ResourceSettings(cores=2),
            config_settings=ConfigSettings(configfiles=[Path(f) for f in configfiles]),
            snakefile=REPO / "Snakefile",
            workdir=Path(workdir or REPO),
        )
        dag = wf.dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(
            executor="dryrun" if dryrun else "local",
            execution_settings=ExecutionSettings(latency_wait=1),
        )


def _planned_jobs(configfiles, tmp_path, targets=("assets",)):
    """Rule name of every job that a dry run of a fresh work folder plans."""
    return sorted(rule for rule, _outputs, _params, _shell in _planned(configfiles, tmp_path, targets))


def _overlay(tmp_path: Path, **extra) -> Path:
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    for key, value in extra.items():
        node = cfg
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    path = tmp_path / f"overlay-{len(list(tmp_path.glob('overlay-*')))}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_default_config_dry_run_plans_every_asset_job(tmp_path):
    overlay = tmp_path / "o.yaml"
    overlay.write_text(yaml.safe_dump({"workdir": str(tmp_path / "w")}))
    jobs = _planned_jobs([overlay], tmp_path)
    counts = {r: jobs.count(r) for r in set(jobs)}
    assert counts["prepare_object"] == 24
    assert counts["decompose_object"] == counts["sample_object_points"] == counts["check_object_poses"] == 24
    assert counts["hand_model"] == counts["fit_hand_spheres"] == counts["find_hand_contacts"] == 3
    assert counts["index_objects"] == counts["index_hands"] == counts["assets"] == 1


def test_partnet_folders_become_articulated_objects_in_the_plan(tmp_path):
    src = tmp_path / "pn" / "7128"
    src.mkdir(parents=True)
    (src / "mobility.urdf").write_text("<robot name='x'/>")  # planning only reads the config
    overlay = tmp_path / "o.yaml"
    overlay.write_text(yaml.safe_dump({"workdir": str(tmp_path / "w"),
                                       "articulation": {"objects": {"count": 2, "partnet": [{"path": str(src)}]}}}))
    jobs = _planned_jobs([overlay], tmp_path, targets=("trajectories",))
    assert jobs.count("make_articulated") == 3  # two procedural + one PartNet folder
    assert jobs.count("seed_articulation") == jobs.count("plan_articulation") == 3  # one per hand


def test_bad_config_fails_before_any_job(tmp_path):
    overlay = _overlay(tmp_path, **{"objects.coacd.treshold": 0.1})
    with pytest.raises(Exception) as e:
        _run([overlay], dryrun=True, workdir=tmp_path)
    assert "treshold" in str(e.value) or "treshold" in repr(e.value.__cause__)
    assert not (tmp_path / "work").exists()


def _mtimes(root: Path) -> dict[str, float]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()
            and "logs" not in p.parts and "benchmarks" not in p.parts}


def test_real_run_then_stale_only_reruns(tmp_path, dag_kernel_cache):
    """A real build of the assets, seed and simulate targets, then real reruns: nothing after no
    change; one object's mesh edit reruns that object, its shard and the aggregations; one hand's
    sphere count reruns its spheres and every shard of it. No articulated object (nothing here
    asserts one; tests/dag/test_generate.py plans their reruns), the session's kernel cache."""
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(meshes / "block.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.08, sections=20).export(meshes / "can.stl")
    sources = [
        {"type": "procedural", "name": "proc", "count": 1, "families": ["box"]},
        {"type": "mesh_dir", "name": "mine", "path": str(meshes)},
    ]
    # every overlay of this build: the same sources, no articulated object, the session's kernels
    same = {"objects.sources": sources, "articulation.objects.count": 0, "kernel_cache": str(dag_kernel_cache)}
    overlay = _overlay(tmp_path, **same)
    work = tmp_path / "work"
    targets = ("assets", "seed", "simulate")
    _run([overlay], workdir=tmp_path, targets=targets)
    objects = pq.read_table(work / "assets" / "objects.parquet").to_pandas()
    assert set(objects["object_id"]) == {"proc-box-0000", "mine-block", "mine-can"}
    hands = pq.read_table(work / "assets" / "hands.parquet").to_pandas()
    assert list(hands["hand"]) == ["inspire"] and hands["num_spheres"].iloc[0] > 0
    # the seed stage: one grasp table per (hand, shard); shard-0000 = proc-box-0000, mine-block
    shard0, shard1 = work / "seed" / "inspire" / "shard-0000.parquet", work / "seed" / "inspire" / "shard-0001.parquet"
    assert shard0.is_file() and shard1.is_file() and (work / "seed" / "summary.json").is_file()
    grasps = pq.read_table(shard0)
    assert {"e_fc", "e_sdf", "q1", "sim_success_all6", "max_penetration_m"} <= set(grasps.schema.names)
    # trajectories and simulator labels: one row per seed grasp, same keys in the same order
    traj = pq.read_table(work / "trajectories" / "inspire" / "shard-0000.parquet")
    labels = pq.read_table(work / "simulate" / "inspire" / "shard-0000.parquet")
    assert traj.num_rows == labels.num_rows == grasps.num_rows
    keys = ["object_id", "scale_m", "pose_id", "grasp_id"]
    assert traj.select(keys).to_pylist() == labels.select(keys).to_pylist() == grasps.select(keys).to_pylist()
    assert set(labels.column("failure_reason").to_pylist()) <= {"ok", "penetration_at_start", "never_touched",
                                                               "dropped", "few_fingers", "unstable"}
    summary = json.loads((work / "simulate" / "summary.json").read_text())
    assert summary["lift"]["inspire"]["rollouts"] == sum(
        pq.read_metadata(p).num_rows for p in (work / "simulate" / "inspire").glob("*.parquet"))
    assert (work / "simulate" / "preview" / "inspire.png").stat().st_size > 1000

    # 1. nothing changed: nothing reruns
    before = _mtimes(work)
    _run([overlay], workdir=tmp_path, targets=targets)
    assert _mtimes(work) == before

    # 2. one object's source file changes: only that object (and the indexes) rerun
    time.sleep(1.1)
    trimesh.creation.box((0.06, 0.04, 0.03)).export(meshes / "block.stl")
    _run([overlay], workdir=tmp_path, targets=targets)
    after = _mtimes(work)
    changed = {k for k in after if after[k] != before.get(k)}
    assert any(k.startswith("assets/objects/mine-block/") for k in changed)
    assert not any(k.startswith(("assets/objects/mine-can/", "assets/objects/proc-box-0000/")) for k in changed)
    assert not any(k.startswith("assets/hands/") for k in changed)
    assert "assets/objects.parquet" in changed
    assert "seed/inspire/shard-0000.parquet" in changed  # holds mine-block
    assert "seed/inspire/shard-0001.parquet" not in changed  # mine-can only
    assert "simulate/inspire/shard-0000.parquet" in changed
    assert "trajectories/inspire/shard-0001.parquet" not in changed
    assert "simulate/inspire/shard-0001.parquet" not in changed

    # 3. one hand's sphere count changes: only its spheres (and the hand index) rerun
    registry_entry = {"spheres_per_link": 6}
    overlay2 = _overlay(tmp_path, **same, **{"hands.registry": {"inspire": registry_entry}})
    before = after
    _run([overlay, overlay2], workdir=tmp_path, targets=targets)
    after = _mtimes(work)
    changed = {k for k in after if after[k] != before.get(k)}
    assert any(k.startswith("assets/hands/inspire/spheres/") for k in changed)
    assert not any(k.startswith(("assets/hands/inspire/model/", "assets/hands/inspire/contacts/")) for k in changed)
    assert not any(k.startswith("assets/objects/") for k in changed)
    assert "assets/hands.parquet" in changed
    assert "seed/inspire/shard-0001.parquet" in changed  # new spheres: every shard of that hand reruns


def _planned(configfiles, tmp_path, targets):
    """(rule name, output paths, params) of every job that a dry run of a fresh work folder plans."""
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        wf = api.workflow(
            resource_settings=ResourceSettings(cores=2),
            config_settings=ConfigSettings(configfiles=[Path(f) for f in configfiles]),
            snakefile=REPO / "Snakefile",
            workdir=tmp_path,
        )
        dag = wf.dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="dryrun")
        return [(job.rule.name, [str(f) for f in job.output], dict(job.params.items()), job.shellcmd or "")
                for job in dag.workflow_api._workflow.dag.jobs]


@pytest.mark.parametrize("overlay, sizes, n_train, n_test", [("synthesis-cpu.yaml", (40, 125, 400), 72, 12),
                                                             ("synthesis-scale.yaml", (10000, 30000, 100000), 520,
                                                              130)])
def test_synthesis_overlays_plan_the_learning_curve(tmp_path, overlay, sizes, n_train, n_test):
    """The learning-curve overlays resolve: one evaluation job whose outputs are every (variant,
    size) model and the curve, over an index whose splits the two sources force."""
    work = tmp_path / "w"
    over = tmp_path / "o.yaml"
    over.write_text(yaml.safe_dump({"workdir": str(work), "kernel_cache": str(tmp_path / "cache")}))
    jobs = _planned([REPO / "config" / overlay, over], tmp_path, ("evaluate",))
    (evaluation,) = [j for j in jobs if j[0] == "evaluate_synthesis"]
    models = sorted(Path(p).name for p in evaluation[1] if p.endswith(".pt"))
    assert models == sorted(f"{v}_n{n}.pt" for v in ("full", "no_sdf", "no_dis") for n in sizes)
    assert {Path(p).name for p in evaluation[1]} >= {"learning_curve.csv", "learning_curve.png"}
    assert "--learning-curve" in evaluation[3] and "learning_curve.png" in evaluation[3]
    assert list(evaluation[2]["config"]["evaluate"]["train_sizes"]) == list(sizes)
    (index,) = [j for j in jobs if j[0] == "index_objects"]
    splits = index[2]["splits"]
    assert sum(s == "train" for s in splits.values()) == n_train and sum(s == "test" for s in splits.values()) == n_test
    assert all(oid.startswith(f"{s}-") for oid, s in splits.items())
    assert not [j for j in jobs if j[0] in ("release", "train_dexsimple", "simulate_lift")]


def test_default_evaluation_plans_no_learning_curve(tmp_path):
    """Without evaluate.train_sizes the evaluation job is the one of before the curve existed."""
    over = tmp_path / "o.yaml"
    over.write_text(yaml.safe_dump({"workdir": str(tmp_path / "w"), "kernel_cache": str(tmp_path / "cache")}))
    jobs = _planned([REPO / "config" / "ci.yaml", over], tmp_path, ("evaluate",))
    (evaluation,) = [j for j in jobs if j[0] == "evaluate_synthesis"]
    assert sorted(Path(p).name for p in evaluation[1] if p.endswith(".pt")) == ["full.pt", "no_dis.pt", "no_sdf.pt"]
    assert "learning_curve" not in evaluation[3] and "train_sizes" not in evaluation[2]["config"]["evaluate"]
    (index,) = [j for j in jobs if j[0] == "index_objects"]
    assert index[2]["splits"] == {}
