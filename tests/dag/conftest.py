"""Every test under tests/dag runs the real Snakemake workflow: marked ``dag``.

``smoke_build``: one local build (``snakemake --cores 2``) of the smoke config (config/ci.yaml with
config/slurm-smoke.yaml: every rule kind of the release, each once; tests/dag/smoke.py), shared by
the session: the report test makes its report from it, the SLURM test compares its release with it.

``dag_kernel_cache``: the one warp kernel cache of every real build of the session (compiled
kernels, no content of a release: docs/decisions.md "One kernel cache for the suite's builds"), so
a kernel is compiled once per session, not once per build."""

from __future__ import annotations

from pathlib import Path

import pytest

from _xdist_units import run_shared_dir
from smoke import SmokeRun, demonstrations, empty_release_reasons, smoke_run, snakemake


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "tests/dag/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.dag)


@pytest.fixture(scope="session")
def dag_kernel_cache(request, tmp_path_factory) -> Path:
    """The warp kernel cache folder (``kernel_cache``) every real build of the session names: the
    first job to launch a kernel compiles it there, every later job of any build loads it. Under
    xdist the run's workers share it (warp writes each module to a folder of its own process, then
    renames it into place, as two jobs of one build already do)."""
    return run_shared_dir(request.config, tmp_path_factory, "warp-kernels")


@pytest.fixture(scope="session")
def smoke_build(tmp_path_factory, dag_kernel_cache) -> SmokeRun:
    """The smoke config built locally, to the release (``snakemake --cores 2``), once per session;
    its release holds lift and articulation demonstrations (else every test that uses it fails,
    with the seed and simulate stages' counts: a change that empties the release is named here, not
    found as a digest mismatch later)."""
    run = smoke_run(tmp_path_factory.mktemp("smoke") / "local", kernel_cache=dag_kernel_cache)
    snakemake(run, "--cores", "2")
    counts = demonstrations(run)
    assert all(counts.values()), f"the smoke release {run.release} holds {counts}: {empty_release_reasons(run)}"
    return run
