"""The smoke config's runs (config/ci.yaml with config/slurm-smoke.yaml: every rule kind of the
release, each once): a run folder with its overlay, and ``python -m snakemake`` on it. The session's
local build of it is the ``smoke_build`` fixture (tests/dag/conftest.py)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from dexdata import paths
from dexdata.config import load_config
from dexdata.release import release_info

REPO = Path(__file__).resolve().parents[2]
SMOKE_CONFIGS = (REPO / "config" / "ci.yaml", REPO / "config" / "slurm-smoke.yaml")
TASKS = ("lift", "articulation")  # the smoke release holds demonstrations of both (config/slurm-smoke.yaml)


@dataclass(frozen=True)
class SmokeRun:
    """A run of the smoke config in ``run_dir``: its config files (the two smoke configs and the
    run's overlay: work folder, kernel cache, release root) and its work folder."""

    run_dir: Path
    configfiles: tuple[Path, ...]
    work: Path

    @property
    def kernel_cache(self) -> Path:
        return Path(load_config(*self.configfiles)["kernel_cache"])

    @property
    def release(self) -> Path:
        """The published release folder: ``<root>/<name>/<version>`` of the resolved config."""
        release = load_config(*self.configfiles)["release"]
        return Path(release["root"]) / release["name"] / release["version"]

    @property
    def receipt(self) -> Path:
        """The release job's receipt in the work folder (where the release went, its content digest)."""
        return self.work / paths.RELEASE_RECEIPT.format(**load_config(*self.configfiles)["release"])


def demonstrations(run: SmokeRun) -> dict[str, int]:
    """task -> demonstrations of the run's release, from its ``meta/info.json`` counts (every hand)."""
    counts = release_info(run.release)["counts"]["by_task_hand"]
    return {task: sum(n for key, n in counts.items() if key.split("/")[0] == task) for task in TASKS}


def empty_release_reasons(run: SmokeRun) -> str:
    """Why a task of the run's release has no demonstration: the seed stage's kept grasps and key
    poses, the simulate stage's labels (per task and hand: successes, failure reasons)."""
    work = run.work
    seed = json.loads((work / paths.SEED_SUMMARY).read_text())
    arti = {p.stem: json.loads(p.read_text()) for p in sorted((work / "articulation" / "seed").glob("*.json"))}
    sim = json.loads((work / paths.SIM_SUMMARY).read_text())
    lines = [f"lift seed {hand}: kept {s['kept']} of {s['started']} starts" for hand, s in seed.items()]
    lines += [f"articulation seed {hand}: kept {s['kept']} of {s['started']} starts" for hand, s in arti.items()]
    lines += [f"{task} simulate {hand}: {s['success']} of {s['rollouts']} succeeded, {s['failure_reasons']}"
              for task, hands in sim.items() for hand, s in hands.items()]
    return "; ".join(lines)


def kernel_caches_of_logs(run: SmokeRun) -> dict[str, set[str]]:
    """Job log (relative to the work folder) -> the kernel cache folders warp's start-up banner names
    in it (``Kernel cache:`` and the folder on the next line), for every job log that has one."""
    found: dict[str, set[str]] = {}
    for log in sorted((run.work / "logs").rglob("*.log")):
        folders = set(re.findall(r"Kernel cache:\s*\n\s*(\S+)", log.read_text(errors="replace")))
        if folders:
            found[str(log.relative_to(run.work))] = folders
    return found


def smoke_run(run_dir: Path, kernel_cache: Path | None = None) -> SmokeRun:
    """A run of the smoke config in ``run_dir`` (made): work folder and release root inside it; the
    warp kernel cache there too unless ``kernel_cache`` names one (compiled kernels, no content: the
    SLURM run reuses the local build's, tests/dag/test_slurm.py)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    work = run_dir / "work"
    overlay = run_dir / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({"workdir": str(work),
                                       "kernel_cache": str(kernel_cache or work / "cache" / "warp"),
                                       "release": {"root": str(run_dir / "releases")}}))
    return SmokeRun(run_dir, (*SMOKE_CONFIGS, overlay), work)


def snakemake(run: SmokeRun, *args: str, env: dict | None = None) -> str:
    """``python -m snakemake`` on the run's config files in its folder; its output (stdout and
    stderr); fails the test with the output's tail when it fails."""
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(REPO / "Snakefile"), "--directory",
           str(run.run_dir), *args, "--configfile", *map(str, run.configfiles)]
    res = subprocess.run(cmd, cwd=run.run_dir, env=env, capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-6000:]
    return out
