"""`snakemake --report report.zip` after a small real run: the figures and tables that the rules mark
with report() are in the zip, with their captions and the workflow description (report/*.rst)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

from smoke import snakemake

TARGETS = ["seed", "simulate"]


def test_report_zip_holds_the_tagged_files_and_captions(smoke_build, tmp_path):
    """The report of the seed and simulate targets of the session's smoke build (a procedural box,
    an articulated drawer, the inspire hand: tests/dag/conftest.py), made after the run."""
    zip_path = tmp_path / "report.zip"
    snakemake(smoke_build, *TARGETS, "--report", str(zip_path))

    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
        text = "\n".join(z.read(n).decode("utf-8", "replace") for n in names
                         if n.endswith((".html", ".js", ".json")))
        summaries = [json.loads(z.read(n)) for n in names if Path(n).name == "summary.json"]
    basenames = [Path(n).name for n in names]
    assert any(n.endswith("report.html") for n in names), names  # Snakemake's own page (the release's: test_generate)
    # tagged: the hand's collision spheres, the seed and simulate summaries, the lift preview
    assert "spheres.png" in basenames and "inspire.png" in basenames, basenames
    assert basenames.count("summary.json") == 2, basenames
    # the simulate summary the report shows counts the smoke build's successes: a lift and an
    # articulation of the inspire hand (the preview, inspire.png, puts successes first)
    simulate = next(d for d in summaries if set(d) == {"lift", "articulation"})
    assert all(simulate[task]["inspire"]["success"] >= 1 for task in ("lift", "articulation")), simulate
    # captions (report/*.rst, rendered with the job's wildcards) and the global description
    assert "successes first, each titled with its simulator label" in text
    assert "Collision spheres fitted to the links of hand" in text
    assert "Seed-stage summary" in text and "Simulator labels" in text
    assert "This report covers one run of the dexdata workflow" in text
    for category in ("Assets", "Seed grasps", "Simulation"):
        assert category in text
