"""`snakemake --report report.zip` after a small real run: the figures and tables that the rules mark
with report() are in the zip, with their captions and the workflow description (report/*.rst)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
TARGETS = ["seed", "simulate"]


def _snakemake(run_dir: Path, overlay: Path, *args: str) -> str:
    cmd = [sys.executable, "-m", "snakemake", *TARGETS, "--snakefile", str(REPO / "Snakefile"),
           "--directory", str(run_dir), "--cores", "2", *args, "--configfile", str(overlay)]
    res = subprocess.run(cmd, cwd=run_dir, capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-4000:]
    return out


def test_report_zip_holds_the_tagged_files_and_captions(tmp_path):
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    cfg["objects"]["sources"] = [{"type": "procedural", "name": "proc", "count": 1, "families": ["box"]}]
    cfg["articulation"]["objects"] = {"count": 1, "families": ["drawer"]}
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump(cfg))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _snakemake(run_dir, overlay)
    zip_path = tmp_path / "report.zip"
    _snakemake(run_dir, overlay, "--report", str(zip_path))

    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
        text = "\n".join(z.read(n).decode("utf-8", "replace") for n in names
                         if n.endswith((".html", ".js", ".json")))
    basenames = [Path(n).name for n in names]
    assert any(n.endswith("report.html") for n in names), names  # Snakemake's own page (the release's: test_generate)
    # tagged: the hand's collision spheres, the seed and simulate summaries, the lift preview
    assert "spheres.png" in basenames and "inspire.png" in basenames, basenames
    assert basenames.count("summary.json") == 2, basenames
    # captions (report/*.rst, rendered with the job's wildcards) and the global description
    assert "successes first, each titled with its simulator label" in text
    assert "Collision spheres fitted to the links of hand" in text
    assert "Seed-stage summary" in text and "Simulator labels" in text
    assert "This report covers one run of the dexdata workflow" in text
    for category in ("Assets", "Seed grasps", "Simulation"):
        assert category in text
