"""The Snakemake profiles in config/profiles (docs/scaling.md): each one dry-runs the workflow
through the CLI (`snakemake --profile config/profiles/<p> -n`) on an overlay of config/ci.yaml and
plans the same jobs; the cluster ones ask for what their executors read (mem_mb, runtime, gpu), and
the Kubernetes one (no shared file system) hands every job paths of its own storage copies.
Only dry-runs: this machine has no cluster."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from dexdata.resources import cost_of, declare

REPO = Path(__file__).resolve().parents[2]

PLUGINS = {
    "local": None,
    "slurm": "snakemake_executor_plugin_slurm",
    "kubernetes": "snakemake_executor_plugin_kubernetes",
}

# the rules that run on config["device"], so ask for a GPU when it is cuda
DEVICE_RULES = {"seed_grasps", "plan_trajectories", "seed_articulation", "plan_articulation",
                "train_dexsimple", "propose", "plan_generated", "train_articulation", "propose_articulation",
                "plan_articulation_generated"}
# the rules that carry their own scheduler resources (the others take the profile's defaults)
HEAVY_RULES = DEVICE_RULES | {"prepare_object", "decompose_object", "sample_object_points",
                              "check_object_poses", "hand_model", "fit_hand_spheres",
                              "find_hand_contacts", "simulate_lift", "preview_trajectories",
                              "simulate_articulation", "seed_dataset", "simulate_generated",
                              "merge_round", "generate_summary", "arti_seed_dataset",
                              "simulate_articulation_generated", "merge_articulation_round"}

# the rules whose declared runtime and mem_mb come from an input file (dexdata.resources)
INPUT_SIZED_RULES = {"decompose_object", "plan_trajectories", "simulate_lift", "simulate_articulation",
                     "propose", "plan_generated", "simulate_generated"}


def _needs_plugin(profile: str):
    module = PLUGINS[profile]
    missing = module is not None and importlib.util.find_spec(module) is None
    return pytest.mark.skipif(missing, reason=f"{module} is not installed (pip install -r environments/requirements.txt)")


PROFILE_PARAMS = [pytest.param(p, marks=_needs_plugin(p)) for p in PLUGINS]


def _overlay(tmp_path: Path, **extra) -> Path:
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    cfg.update(extra)
    path = tmp_path / f"overlay-{len(list(tmp_path.glob('overlay-*')))}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _dry_run(profile: str, tmp_path: Path, overlay: Path, *args: str) -> str:
    """stdout + stderr of `snakemake --profile <profile> -n -p` (run directory in tmp_path)."""
    run_dir = tmp_path / f"run-{profile}"
    run_dir.mkdir(exist_ok=True)
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(REPO / "Snakefile"),
           "--profile", str(REPO / "config" / "profiles" / profile), "--directory", str(run_dir),
           "--dry-run", "--printshellcmds", "--configfile", str(overlay), *args]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-4000:]
    return out


def _job_counts(out: str) -> dict[str, int]:
    """The first 'Job stats' table of a dry run: rule -> number of jobs."""
    counts, table = {}, out.split("Job stats:", 1)[1].splitlines()
    for line in table[3:]:
        name, _, n = line.rpartition(" ")
        if not line.strip() or name.strip() == "total":
            break
        counts[name.strip()] = int(n)
    return counts


def _jobs(out: str) -> list[dict]:
    """Every planned job: its rule, input line, resources (name -> str) and shell command."""
    jobs: list[dict] = []
    for line in out.splitlines():
        m = re.match(r"^(?:local)?rule (\w+):$", line)
        if m:
            jobs.append({"rule": m.group(1), "input": "", "resources": {}, "shell": ""})
        elif jobs and line.startswith("    input: "):
            jobs[-1]["input"] = line[len("    input: "):]
        elif jobs and line.startswith("    resources: "):
            pairs = line[len("    resources: "):].split(", ")
            jobs[-1]["resources"] = dict(p.split("=", 1) for p in pairs)
        elif jobs and line.startswith("Shell command: "):
            jobs[-1]["shell"] = line[len("Shell command: "):]
    return jobs


def _expected_counts(overlay: Path) -> dict[str, int]:
    """The default target's plan for a config with procedural objects only."""
    cfg = yaml.safe_load(overlay.read_text())
    objects = sum(s["count"] for s in cfg["objects"]["sources"])
    hands = len(cfg["hands"]["build"])
    shards = math.ceil(objects / cfg["grasp"]["shard_size"])
    rounds = cfg["generate"]["rounds"]
    counts = {r: objects for r in ("prepare_object", "decompose_object", "sample_object_points",
                                   "check_object_poses")}
    counts |= {r: hands for r in ("hand_model", "fit_hand_spheres", "find_hand_contacts",
                                  "preview_trajectories", "seed_articulation", "plan_articulation",
                                  "simulate_articulation", "seed_dataset")}
    counts |= {r: hands * shards for r in ("seed_grasps", "plan_trajectories", "simulate_lift")}
    counts |= {r: hands * rounds for r in ("train_dexsimple", "propose", "merge_round")}
    counts["arti_seed_dataset"] = hands
    counts |= {r: hands * rounds for r in ("train_articulation", "propose_articulation", "plan_articulation_generated",
                                           "simulate_articulation_generated", "merge_articulation_round")}
    round_size = cfg["generate"].get("shard_size") or objects
    round_shards = math.ceil(objects / round_size)
    counts |= {r: hands * rounds * round_shards for r in ("plan_generated", "simulate_generated")}
    counts["make_articulated"] = cfg["articulation"]["objects"]["count"]
    counts |= {r: 1 for r in ("index_objects", "index_hands", "seed_summary", "simulate_summary",
                              "generate_summary", "release_config", "release", "all")}
    return counts


@pytest.mark.parametrize("profile", PROFILE_PARAMS)
def test_profile_dry_run_plans_every_job(profile, tmp_path):
    overlay = _overlay(tmp_path)
    out = _dry_run(profile, tmp_path, overlay)
    assert _job_counts(out) == _expected_counts(overlay)
    jobs = _jobs(out)
    assert {j["rule"] for j in jobs} == set(_expected_counts(overlay))
    if profile == "local":
        return
    for job in jobs:
        if job["rule"] in HEAVY_RULES:
            res = job["resources"]
            if job["rule"] in INPUT_SIZED_RULES and profile != "kubernetes":
                # read from an input not built yet: evaluated when it is (Kubernetes, no shared file
                # system: the config's upper bound)
                assert res["mem_mb"] == res["runtime"] == "<TBD>", job
            else:
                assert int(res["mem_mb"]) >= 1000 and int(res["runtime"]) >= 10, job
            assert "gpu" not in res, job  # device: cpu asks for no GPU
    # training declares its measured cost (dexdata.resources) for the config's Adam steps
    cfg = yaml.safe_load(overlay.read_text())
    expected = declare([(cost_of("train_dexsimple"), cfg["generate"]["train"]["steps"])])
    train = next(j for j in jobs if j["rule"] == "train_dexsimple")
    assert (int(train["resources"]["runtime"]), int(train["resources"]["mem_mb"])) == expected


@pytest.mark.parametrize("profile", [p for p in PROFILE_PARAMS if p.values[0] != "local"])
def test_device_rules_ask_for_a_gpu_on_cuda(profile, tmp_path):
    overlay = _overlay(tmp_path, device="cuda")
    jobs = _jobs(_dry_run(profile, tmp_path, overlay))
    for job in jobs:
        gpu = job["resources"].get("gpu")
        assert gpu == ("1" if job["rule"] in DEVICE_RULES else None), job
        if profile == "kubernetes":  # the plugin refuses a GPU request without a vendor
            assert job["resources"].get("gpu_manufacturer") == "nvidia", job


def test_the_gpu_config_plans_one_gpu_per_device_job_under_a_gpu_budget(tmp_path):
    """`snakemake --resources gpu=2` on config/gpu.yaml (made small: four objects, two hands): every
    job of a device rule asks for one GPU (each runs on a device of its own, dexdata.devices), the
    others for none, so Snakemake runs two GPU jobs at a time."""
    cfg = yaml.safe_load((REPO / "config" / "gpu.yaml").read_text())
    assert cfg["device"] == "cuda"
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    cfg["objects"]["sources"] = [{"type": "procedural", "name": "proc", "count": 4, "families": ["box", "mug"]}]
    cfg["hands"]["build"] = ["shadow", "inspire"]
    cfg["grasp"]["shard_size"] = 2
    cfg["generate"]["shard_size"] = 2
    cfg["articulation"] = {"objects": {"count": 2, "families": ["drawer", "door_cabinet"]}}
    overlay = tmp_path / "gpu-small.yaml"
    overlay.write_text(yaml.safe_dump(cfg))
    out = _dry_run("local", tmp_path, overlay, "--cores", "64", "--resources", "gpu=2")
    jobs = _jobs(out)
    assert _job_counts(out) == _expected_counts(overlay)
    device_jobs = [j for j in jobs if j["rule"] in DEVICE_RULES]
    assert {j["rule"] for j in device_jobs} == DEVICE_RULES and len(device_jobs) >= 20
    for job in jobs:
        assert job["resources"].get("gpu") == ("1" if job["rule"] in DEVICE_RULES else None), job
        if job["rule"] in DEVICE_RULES:
            assert " --device cuda " in job["shell"], job  # resolved to the job's own device when it runs


def test_a_mujoco_warp_filter_on_cuda_asks_for_a_gpu_per_simulation_job(tmp_path):
    """MuJoCo Warp is a GPU engine: with it among the simulation engines and device cuda, the lift
    simulation jobs ask for one GPU too (and lease a device of their own, dexdata.devices)."""
    overlay = _overlay(tmp_path, device="cuda", simulate={"backend": "mjwarp"})
    jobs = _jobs(_dry_run("local", tmp_path, overlay, "--resources", "gpu=2"))
    gpu_rules = DEVICE_RULES | {"simulate_lift", "simulate_generated", "simulate_articulation"}
    assert {j["rule"] for j in jobs} >= gpu_rules
    for job in jobs:
        assert job["resources"].get("gpu") == ("1" if job["rule"] in gpu_rules else None), job


@pytest.mark.parametrize("profile", [p for p in PROFILE_PARAMS if p.values[0] == "slurm"])
def test_set_resources_overrides_one_rule(profile, tmp_path):
    """A per-rule override (a profile's set-resources, here the same flag on the command line)."""
    overlay = _overlay(tmp_path)
    out = _dry_run(profile, tmp_path, overlay, "--set-resources", "seed_grasps:runtime=240",
                   "seed_grasps:slurm_partition=gpu")
    for job in _jobs(out):
        if job["rule"] == "seed_grasps":
            assert job["resources"]["runtime"] == "240" and job["resources"]["slurm_partition"] == "gpu"
        elif job["rule"] == "plan_trajectories":
            assert job["resources"]["runtime"] != "240" and "slurm_partition" not in job["resources"]


@pytest.mark.parametrize("profile", [p for p in PROFILE_PARAMS if p.values[0] == "kubernetes"])
def test_kubernetes_jobs_read_their_storage_copies(profile, tmp_path):
    """No shared file system: work-folder files go through the default storage (the profile's fs
    prefix), so every folder a job is told about is its local copy; files outside the work
    folder (the hand descriptions in site-packages) are local() and stay where they are."""
    overlay = _overlay(tmp_path)
    out = _dry_run(profile, tmp_path, overlay)
    work = str(tmp_path / "work")
    copy = ".snakemake/storage/fs/mnt/dexdata" + work
    jobs = _jobs(out)
    hand_model = next(j for j in jobs if j["rule"] == "hand_model")
    assert hand_model["input"].endswith("inspire_hand_right.urdf")  # a local file, not in storage
    assert "(in storage)" not in hand_model["input"] and not hand_model["input"].startswith("/mnt")
    flags = r"--(?:hand-dirs?|object-dirs|stable-dirs|workdir|models-dir|model-dir|prepared|out)"
    checked = 0
    for job in jobs:
        for m in re.finditer(flags + r" ((?:(?!--)\S+ ?)+)", job["shell"]):
            for path in m.group(1).split():
                if path.startswith(("/", ".snakemake")) or path.startswith(work):
                    assert path.startswith(copy), (job["rule"], path)
                    checked += 1
    assert checked > 50


def _scan_like(subdivisions: int) -> trimesh.Trimesh:
    """A closed, manifold, bumpy blob (as benchmarks/job_cost.py's scan-like objects)."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.05)
    v = mesh.vertices / 0.05
    r = 1.0 + 0.2 * np.clip(v[:, 0], 0, None) ** 4 + 0.01 * np.random.default_rng(0).normal(size=len(v))
    return trimesh.Trimesh(v * r[:, None] * 0.05, mesh.faces, process=False)


def test_heavy_jobs_declare_what_their_input_costs(tmp_path):
    """Issue #13: runtime and mem_mb grow with the input. prepare_object: from the source file's
    size (known when planning); decompose_object: from the prepared mesh's faces, read when its
    input exists (before that: the config's max_faces bound)."""
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(meshes / "box.stl")
    scan = _scan_like(6)  # 81,920 faces, 4 MB
    scan.export(meshes / "scan.stl")
    overlay = _overlay(tmp_path, objects={"sources": [{"type": "mesh_dir", "name": "mine", "path": str(meshes)}]})
    run_dir = tmp_path / "run-local"
    run_dir.mkdir()
    work = tmp_path / "work" / "assets" / "objects"
    coacd = [str(work / o / "coacd") for o in ("mine-box", "mine-scan")]
    defaults = {"attempt": 1}

    def planned(rule):
        jobs = [j for j in _jobs(_dry_run("local", tmp_path, overlay, "--until", "decompose_object"))
                if j["rule"] == rule]
        return {("scan" if "scan" in j["input"] else "box"): (int(j["resources"]["runtime"]),
                                                                  int(j["resources"]["mem_mb"]))
                for j in jobs if j["resources"]["runtime"] != "<TBD>"}

    prepare = planned("prepare_object")
    size_mb = {"box": (meshes / "box.stl").stat().st_size / 1e6, "scan": (meshes / "scan.stl").stat().st_size / 1e6}
    assert prepare == {k: declare([(cost_of("prepare_object"), size_mb[k])], **defaults) for k in size_mb}
    assert prepare["scan"][1] > prepare["box"][1]
    assert planned("decompose_object") == {}  # <TBD>: the prepared meshes are not built yet
    # build the prepared meshes; the CoACD jobs now declare from their faces
    cmd = [sys.executable, "-m", "snakemake", *[c.replace("coacd", "prepared") for c in coacd], "--snakefile",
           str(REPO / "Snakefile"), "--cores", "2", "--directory", str(run_dir), "--configfile", str(overlay)]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    faces = {k: json.loads((work / f"mine-{k}" / "prepared" / "prepare.json").read_text())["num_faces"]
             for k in ("box", "scan")}
    assert faces["box"] < 100 < 20000 < faces["scan"]  # the scan is kept as it is (decimation would open it)
    decompose = planned("decompose_object")
    assert decompose == {k: declare([(cost_of("decompose_object"), faces[k])], **defaults) for k in faces}
    assert decompose["scan"][0] > 60 > decompose["box"][0] == 10  # over an hour against the 10-min floor
