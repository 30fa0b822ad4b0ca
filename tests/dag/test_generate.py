"""The generate stage and the release through the real Snakemake DAG, on one small build shared
by the tests of this module (a procedural box and cylinder in shard-0000, a mesh-folder can alone
in shard-0001, the inspire hand, one round):

- seed -> round 1: the dataset grows, the release verifies, a corrupted copy does not;
- a second build from an empty work folder gives byte-identical work tables and release files;
- stale-only reruns, by the list of planned jobs: nothing after a full build; a model
  hyperparameter reruns from training on; raising the rounds plans only the new round; editing one
  object's mesh reruns only that object's jobs, its shard and the aggregations downstream; moving
  the kernel cache reruns nothing; a simulate.rollout key reruns the simulation and what follows;
- immutability: the same version with other content fails and leaves the published files alone.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

import pyarrow.parquet as pq
import torch
import trimesh
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, ExecutionSettings, OutputSettings, ResourceSettings

REPO = Path(__file__).resolve().parents[2]
CI = REPO / "config" / "ci.yaml"
TARGETS = ("generate", "release")
CI_RELEASE = yaml.safe_load(CI.read_text())["release"]["name"]  # the CI config's own release name


def _workflow(api, configfiles, workdir):
    return api.workflow(resource_settings=ResourceSettings(cores=2),
                        config_settings=ConfigSettings(configfiles=[Path(f) for f in configfiles]),
                        snakefile=REPO / "Snakefile", workdir=Path(workdir))


def _run(configfiles, workdir, targets):
    with SnakemakeApi(OutputSettings(quiet=None)) as api:
        dag = _workflow(api, configfiles, workdir).dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="local", execution_settings=ExecutionSettings(latency_wait=1))


def _planned_jobs(configfiles, workdir, targets):
    """(rule, wildcards) of every job a dry run plans, sorted."""
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        dag = _workflow(api, configfiles, workdir).dag(DAGSettings(targets=set(targets)))
        dag.execute_workflow(executor="dryrun")
        return sorted((job.rule.name, tuple(sorted(dict(job.wildcards).items()))) for job in
                      dag.workflow_api._workflow.dag.needrun_jobs(exclude_finished=False))


def _planned(configfiles, workdir, targets):
    return [(rule, dict(wc).get("round")) for rule, wc in _planned_jobs(configfiles, workdir, targets)]


def _overlay(tmp_path: Path, name: str, release: dict | None = None, train: dict | None = None,
             work: str = "work", kernel_cache: Path | None = None, **generate) -> Path:
    """The module's config over ci.yaml, work folder ``work``; ``kernel_cache`` None: under the work
    folder, else that folder (the session's, ``dag_kernel_cache``: compiled kernels, no content)."""
    cfg = yaml.safe_load(CI.read_text())
    cfg["workdir"] = str(tmp_path / work)
    cfg["kernel_cache"] = str(kernel_cache or tmp_path / work / "cache")
    cfg["objects"]["sources"] = [
        {"type": "procedural", "name": "proc", "count": 2, "families": ["box", "cylinder"]},
        {"type": "mesh_dir", "name": "mine", "path": str(tmp_path / "meshes")},
    ]
    # enough seed grasps that some lift: the round needs successes to learn from
    cfg["grasp"].update(grasps_per_item=12, steps=150, shard_size=2,
                        annealing={"stepsize_period": 5, "annealing_period": 3})
    # the rounds' planning and simulation in shards of two objects too (shard-0000, shard-0001)
    cfg["generate"] = {**cfg["generate"], "shard_size": 2, **generate}
    if train:
        cfg["generate"]["train"] = {**cfg["generate"]["train"], **train}
    cfg["release"] = {"root": str(tmp_path / f"releases-{work}"), **(release or {})}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def _meshes(tmp_path: Path) -> Path:
    d = tmp_path / "meshes"
    d.mkdir(exist_ok=True)
    trimesh.creation.cylinder(radius=0.025, height=0.07, sections=24).export(d / "can.stl")
    return d


@pytest.fixture(scope="module")
def built(tmp_path_factory, dag_kernel_cache):
    """One full build of the module's config (work folder ``work``, the session's kernel cache),
    shared by the tests below."""
    tmp = tmp_path_factory.mktemp("generate")
    _meshes(tmp)
    overlay = _overlay(tmp, "r1.yaml", kernel_cache=dag_kernel_cache, rounds=1)
    _run([CI, overlay], tmp, TARGETS)
    return tmp, overlay


def _kernels(overlay: Path) -> Path:
    """The kernel cache an overlay names: every overlay of the module names the build's."""
    return Path(yaml.safe_load(overlay.read_text())["kernel_cache"])


def _release(tmp: Path, work: str = "work", version: str = "0.1.0", name: str = CI_RELEASE) -> Path:
    return tmp / f"releases-{work}" / name / version


def test_one_round_grows_the_dataset_and_the_release_verifies(built):
    tmp_path, overlay = built
    work = tmp_path / "work" / "generate"
    r0 = pq.read_table(work / "inspire" / "round-0" / "dataset.parquet")
    r1 = pq.read_table(work / "inspire" / "round-1" / "dataset.parquet")
    assert r0.num_rows > 0, "the seed stage produced no lift success to start from"
    assert r1.num_rows > r0.num_rows
    assert r1.slice(0, r0.num_rows).select(["demo_id"]).equals(r0.select(["demo_id"]))  # round 0 rows kept
    new = r1.slice(r0.num_rows)
    assert set(new.column("round").to_pylist()) == {1} and set(new.column("source").to_pylist()) == {"generated"}
    assert len(set(r1.column("demo_id").to_pylist())) == r1.num_rows
    proposals = json.loads((work / "inspire" / "round-1" / "r1-proposals.json").read_text())
    assert proposals["proposals"] == min(24, 10 * r0.num_rows)
    ckpt = work / "inspire" / "round-1" / "dexsimple.pt"
    assert ckpt.stat().st_size > 10_000 and (work / "inspire" / "round-1" / "training_curves.png").is_file()
    summary = json.loads((work / "summary.json").read_text())
    rows = {(r["hand"], r["round"]): r for r in summary["rounds"] if r["task"] == "lift"}
    assert rows[("inspire", 0)]["size"] == r0.num_rows and rows[("inspire", 1)]["size"] == r1.num_rows
    assert (work / "summary.csv").read_text().startswith("task,hand,round,size")
    assert (work / "report" / "inspire" / "entropy.png").is_file()

    # the articulation round beside it: it grows the articulation dataset, or, when the seed found no
    # articulation success (usual on this tiny config), trains nothing and proposes nothing
    arti = work / "articulation" / "inspire"
    a0, a1 = (pq.read_table(arti / f"round-{r}" / "keys.parquet") for r in (0, 1))
    state = torch.load(arti / "round-1" / "dexsimple.pt", weights_only=False)
    arti_proposals = json.loads((arti / "round-1" / "r1-proposals.json").read_text())
    if a0.num_rows == 0:
        assert state["trained"] is False and arti_proposals["proposals"] == 0 and a1.num_rows == 0
    else:
        assert state["trained"] and arti_proposals["proposals"] == min(32, 10 * a0.num_rows)
        assert a1.slice(0, a0.num_rows).select(["grasp_id"]).equals(a0.select(["grasp_id"]))
        assert set(a1.slice(a0.num_rows).column("round").to_pylist()) <= {1}
    assert rows[("inspire", 1)]["task"] == "lift"
    arti_rows = {(r["hand"], r["round"]): r for r in summary["rounds"] if r["task"] == "articulation"}
    assert arti_rows[("inspire", 0)]["size"] == a0.num_rows and arti_rows[("inspire", 1)]["size"] == a1.num_rows

    # the release: every accepted demonstration, checksums, counts, loadable
    from dexdata import load_release
    from dexdata.release import release_info, verify_release
    from dexdata.release.schema import trajectory_frames

    rel = _release(tmp_path)
    assert verify_release(rel) == []
    info = release_info(rel)
    assert info["counts"]["by_task_hand"]["lift/inspire"] == r1.num_rows
    assert info["counts"]["by_task_hand"]["articulation/inspire"] == a1.num_rows  # the last articulation round
    # articulation rows are listed even when none succeeded (often on this tiny config; the LeRobot
    # and release unit tests cover articulation rows)
    assert "articulation/inspire" in info["counts"]["by_task_hand"]
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    assert len(frame) == r1.num_rows and set(frame["split"]) <= {"train", "test"}
    num_dof, num_frames = info["features"]["trajectory_by_dof"]["per"]["lift/inspire"]["shape"]
    assert num_frames == 64 and num_dof == len(info["features"]["trajectory_by_dof"]["per"]["lift/inspire"]["names"])
    assert frame["trajectory_by_dof"].iloc[0].shape == (num_dof,)  # format 2.0: one series per DoF
    assert trajectory_frames(frame.iloc[0]).shape == (64, num_dof)  # read as 64 frames
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert manifest["git"]["commit"] and manifest["inputs_sha256"] and manifest["code_sha256"]["model"]
    assert set(manifest["files_sha256"]) >= {"README.md", "croissant.json", "report.html", "meta/info.json"}
    assert (rel / "README.md").read_text().startswith("---\nlicense:")
    croissant = json.loads((rel / "croissant.json").read_text())
    assert {r["@id"] for r in croissant["recordSet"]} == set(info["counts"]["by_task_hand"])
    # the LeRobot export of the real release: one episode per demonstration of the hand
    from dexdata.export import export_lerobot

    exported = export_lerobot(rel, tmp_path / "lerobot", hand="inspire")
    episodes = pq.read_table(tmp_path / "lerobot" / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert episodes.num_rows == sum(info["counts"]["by_task_hand"][f"{t}/inspire"] for t in ("lift", "articulation"))
    assert exported["datasets"]["inspire"]["frames"] == sum(episodes.column("length").to_pylist()) > 0
    # a corrupted copy does not verify
    bad = tmp_path / "bad"
    shutil.copytree(rel, bad)
    part = next((bad / "data" / "lift" / "inspire").glob("part-*.parquet"))
    part.write_bytes(part.read_bytes()[:-10] + b"0123456789")
    (bad / "data" / "lift" / "inspire" / "extra.parquet").write_bytes(b"x")
    problems = verify_release(bad)
    assert any("sha256 differs" in p for p in problems) and any("not listed" in p for p in problems)


def _files(root: Path, patterns: tuple[str, ...]) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for pat in patterns for p in sorted(root.glob(pat))}


def test_a_build_from_scratch_is_byte_identical(built):
    """A second build from an empty work folder (the kernel cache is the first build's: compiled
    kernels, no content) gives the first build's release and work tables, byte for byte."""
    tmp_path, overlay = built
    overlay = _overlay(tmp_path, "again.yaml", work="again", kernel_cache=_kernels(overlay), rounds=1)
    assert not (tmp_path / "again").exists()
    _run([CI, overlay], tmp_path, TARGETS)
    a, b = _release(tmp_path), _release(tmp_path, work="again")
    patterns = ("data/*/*/*.parquet", "meta/info.json", "croissant.json", "README.md", "report.html")
    first, second = _files(a, patterns), _files(b, patterns)
    assert len([k for k in first if k.endswith(".parquet")]) >= 2 and list(first) == list(second)
    assert [k for k in first if first[k] != second[k]] == []
    digests = [json.loads((r / "meta" / "manifest.json").read_text())["content_sha256"] for r in (a, b)]
    assert digests[0] == digests[1]
    # the work tables on the way are identical too (seed grasps, trajectories, round datasets) ...
    tables = ("seed/inspire/*.parquet", "trajectories/inspire/*.parquet", "generate/inspire/round-*/dataset.parquet",
              "generate/inspire/round-*/r*-proposals.parquet", "generate/inspire/round-*/r*-trajectories/*.parquet")
    wa, wb = _files(tmp_path / "work", tables), _files(tmp_path / "again", tables)
    assert len(wa) >= 8 and list(wa) == list(wb) and [k for k in wa if wa[k] != wb[k]] == []
    # ... and the simulator labels are, but for each rollout's wall time (a measurement by design)
    labels = ("simulate/inspire/*.parquet", "generate/inspire/round-*/r*-simulate/*.parquet")
    la, lb = _files(tmp_path / "work", labels), _files(tmp_path / "again", labels)
    assert len(la) >= 4 and list(la) == list(lb)
    for name in la:
        a, b = (pq.read_table(root / name) for root in (tmp_path / "work", tmp_path / "again"))
        assert a.drop_columns(["wall_seconds"]).equals(b.drop_columns(["wall_seconds"])), name


def test_nothing_to_do_after_a_full_build_and_a_new_round_plans_only_itself(built):
    tmp_path, overlay = built
    assert _planned([CI, overlay], tmp_path, TARGETS) == []
    overlay2 = _overlay(tmp_path, "r2.yaml", kernel_cache=_kernels(overlay), rounds=2)
    planned = _planned([CI, overlay2], tmp_path, ("generate",))
    rules = {name for name, _ in planned}
    assert rules == {"train_dexsimple", "propose", "plan_generated", "simulate_generated", "merge_round",
                     "generate_summary", "generate"} | ARTI_ROUND_RULES
    assert {r for name, r in planned if name not in ("generate_summary", "generate")} == {"2"}


DOWNSTREAM_OF_TRAINING = {"train_dexsimple", "propose", "plan_generated", "simulate_generated", "merge_round",
                          "generate_summary", "generate", "release"}
# the articulation rounds' jobs (generate.train is theirs too, under generate.articulation.train)
ARTI_ROUND_RULES = {"train_articulation", "propose_articulation", "plan_articulation_generated",
                    "simulate_articulation_generated", "merge_articulation_round"}
# a config change also rewrites the release's config file (rule release_config)
CONFIG_CHANGE = {"release_config"}


def test_a_model_hyperparameter_reruns_from_training_on(built):
    tmp_path, overlay = built
    overlay = _overlay(tmp_path, "lr.yaml", train={"lr": 5e-4}, kernel_cache=_kernels(overlay), rounds=1)
    planned = _planned_jobs([CI, overlay], tmp_path, TARGETS)
    assert {rule for rule, _ in planned} == DOWNSTREAM_OF_TRAINING | ARTI_ROUND_RULES | CONFIG_CHANGE
    assert sorted(dict(wc)["round"] for rule, wc in planned if rule == "train_dexsimple") == ["1"]


def test_editing_one_mesh_reruns_only_that_object_and_what_aggregates_it(built):
    tmp_path, overlay = built
    index = pq.read_table(tmp_path / "work" / "assets" / "objects.parquet").to_pylist()
    ids = sorted({r["object_id"] for r in index})
    assert ids == ["mine-can", "proc-box-0000", "proc-cylinder-0001"]
    mesh = tmp_path / "meshes" / "can.stl"
    stat = mesh.stat()
    original = mesh.read_bytes()
    time.sleep(1.1)
    trimesh.creation.cylinder(radius=0.027, height=0.07, sections=24).export(mesh)
    try:
        planned = _planned_jobs([CI, overlay], tmp_path, TARGETS)
    finally:  # put the mesh back as it was (bytes and time): the build is current again
        mesh.write_bytes(original)
        os.utime(mesh, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    rules = {rule for rule, _ in planned}
    per_object = {"prepare_object", "decompose_object", "sample_object_points", "check_object_poses"}
    per_shard = {"seed_grasps", "plan_trajectories", "simulate_lift"}
    assert per_object | per_shard <= rules
    for rule, wc in planned:
        wc = dict(wc)
        if rule in per_object:
            assert wc["object_id"] == "mine-can", (rule, wc)
        if "shard" in wc and "round" not in wc:  # two objects per shard in enumeration order: shard-0001
            assert wc["shard"] == "shard-0001", (rule, wc)  # is mine-can alone (the rounds retrain on all)
    # nothing of the hand, of the articulated objects, or of the procedural objects' shard-0000
    assert not rules & {"hand_model", "fit_hand_spheres", "find_hand_contacts", "index_hands", "make_articulated",
                        "seed_articulation", "plan_articulation", "simulate_articulation"}
    # the aggregations downstream do rerun: indexes, summaries, the rounds (trained on all objects), the release
    assert {"index_objects", "seed_dataset", "generate_summary", "release"} <= rules
    assert DOWNSTREAM_OF_TRAINING <= rules
    assert _planned([CI, overlay], tmp_path, TARGETS) == []  # mesh restored: current again


def _edited(tmp_path: Path, overlay: Path, name: str, edit) -> Path:
    """A copy of the build's overlay with ``edit(cfg)`` applied."""
    cfg = yaml.safe_load(overlay.read_text())
    edit(cfg)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_moving_the_kernel_cache_reruns_nothing(built):
    """kernel_cache is a cache location: the jobs get it as a param Snakemake's params trigger does
    not record (rules/common.smk: NotATrigger), so no job reruns on it, the release neither."""
    tmp_path, overlay = built
    moved = _edited(tmp_path, overlay, "cache.yaml", lambda c: c.update(kernel_cache=str(tmp_path / "elsewhere")))
    assert _planned([CI, moved], tmp_path, TARGETS) == []


ASSET_SEED_TRAJECTORY_RULES = {"prepare_object", "decompose_object", "sample_object_points", "check_object_poses",
                               "index_objects", "hand_model", "fit_hand_spheres", "find_hand_contacts", "index_hands",
                               "make_articulated", "seed_grasps", "seed_summary", "plan_trajectories",
                               "seed_articulation", "plan_articulation"}


def test_a_rollout_key_reruns_only_the_simulation_and_what_follows(built):
    """simulate.rollout is read by the simulation jobs only: they rerun, with the jobs downstream of
    their labels (round 0 and the rounds, summaries, previews, the release); no asset, seed or
    trajectory job does."""
    tmp_path, overlay = built
    friction = _edited(tmp_path, overlay, "friction.yaml",
                       lambda c: c.setdefault("simulate", {}).setdefault("rollout", {}).update(friction=0.9))
    rules = {rule for rule, _ in _planned_jobs([CI, friction], tmp_path, TARGETS)}
    assert {"simulate_lift", "simulate_articulation", "simulate_generated", "seed_dataset",
            "arti_seed_dataset"} <= rules
    assert not rules & ASSET_SEED_TRAJECTORY_RULES, rules & ASSET_SEED_TRAJECTORY_RULES
    assert rules <= {"simulate_lift", "simulate_articulation", "simulate_generated", "seed_dataset",
                     "arti_seed_dataset"} | DOWNSTREAM_OF_TRAINING | ARTI_ROUND_RULES | CONFIG_CHANGE, rules
    # another key of the same block reruns none of them: the preview count is the previews' only
    # (not built here), where the whole block passed to the simulation reran it all; the release
    # does rerun, as on any key: its manifest records the resolved config
    count = _edited(tmp_path, overlay, "preview.yaml", lambda c: c.setdefault("simulate", {}).update(preview_count=2))
    assert _planned([CI, count], tmp_path, TARGETS) == [("release", None), ("release_config", None)]


def test_the_snakemake_report_holds_the_release_report(built):
    tmp_path, overlay = built
    zip_path = tmp_path / "report.zip"
    subprocess.run([sys.executable, "-m", "snakemake", "--snakefile", str(REPO / "Snakefile"), "--directory",
                    str(tmp_path), "--configfile", str(CI), str(overlay), "--report", str(zip_path), *TARGETS],
                   check=True, capture_output=True, text=True)
    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
        tagged = [n for n in names if n.endswith("0.1.0-report.html")]
        assert len(tagged) == 1, names
        assert z.read(tagged[0]) == (_release(tmp_path) / "report.html").read_bytes()
        text = z.read(next(n for n in names if n.endswith("report/report.html"))).decode("utf-8", "replace")
    assert "The published release's" in text and "Release" in text
    assert any(n.endswith("training_curves.png") for n in names)


def test_the_default_configs_release_publishes_beside_the_ci_release(built):
    """A default run and a CI run in one checkout (issue #16): the module's build publishes under the
    CI config's name; then the release under the default config's name, with other content (one row
    per part file, as a default run's release differs from a CI run's), publishes beside it in the
    same release root: only the release_config and release jobs run, no immutability guard fires,
    both verify and the CI release keeps its bytes."""
    from dexdata.config import load_config
    from dexdata.release import verify_release

    tmp_path, overlay = built
    default_name = load_config()["release"]["name"]
    assert default_name != CI_RELEASE
    ci_rel = _release(tmp_path)
    before = {p.relative_to(ci_rel): p.read_bytes() for p in ci_rel.rglob("*") if p.is_file()}
    default_named = _overlay(tmp_path, "default-named.yaml", release={"name": default_name, "rows_per_file": 1},
                             kernel_cache=_kernels(overlay), rounds=1)
    assert _planned([CI, default_named], tmp_path, ("release",)) == [("release", None), ("release_config", None)]
    _run([CI, default_named], tmp_path, ("release",))
    default_rel = _release(tmp_path, name=default_name)
    assert verify_release(default_rel) == [] and verify_release(ci_rel) == []
    assert {p.relative_to(ci_rel): p.read_bytes() for p in ci_rel.rglob("*") if p.is_file()} == before
    digests = [json.loads((r / "meta" / "manifest.json").read_text())["content_sha256"] for r in (ci_rel, default_rel)]
    assert digests[0] != digests[1]
    # the release job read the config from the file rule release_config wrote
    resolved = tmp_path / "work" / "release" / default_name / "0.1.0-config.json"
    assert json.loads(resolved.read_text())["release"]["name"] == default_name


def test_the_same_version_with_other_content_fails_and_a_new_version_publishes(built):
    from dexdata.release import verify_release

    tmp_path, overlay = built
    rel = _release(tmp_path)
    # the same version with other content (one row per part file) fails and keeps the published one
    before = {p.relative_to(rel): p.read_bytes() for p in rel.rglob("*") if p.is_file()}
    overlay3 = _overlay(tmp_path, "r1b.yaml", release={"rows_per_file": 1}, kernel_cache=_kernels(overlay), rounds=1)
    with pytest.raises(Exception):
        _run([CI, overlay3], tmp_path, ("release",))
    log = (tmp_path / "work" / "logs" / "release" / "release" / f"{CI_RELEASE}-0.1.0.log").read_text()
    assert "already published with other content" in log and "bump release.version" in log
    assert {p.relative_to(rel): p.read_bytes() for p in rel.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in rel.parent.iterdir()) == ["0.1.0"]
    # ... and a new version publishes next to it
    overlay4 = _overlay(tmp_path, "r1c.yaml", release={"rows_per_file": 1, "version": "0.2.0"},
                        kernel_cache=_kernels(overlay), rounds=1)
    _run([CI, overlay4], tmp_path, ("release",))
    assert verify_release(_release(tmp_path, version="0.2.0")) == []

