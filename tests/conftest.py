"""Shared fixtures: tiny real assets written to pytest's tmp folders; how the tests are split over
pytest-xdist's workers (tests/_xdist_units.py)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from _xdist_units import assign_units, auto_workers, distributed
from dexdata.physics import available_backends

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")

REPO_ROOT = Path(__file__).resolve().parents[1]

# Session fixtures that build something expensive: their users run on one xdist worker
# (tests/_xdist_units.py), so each is built once a run, as in a serial one.
SHARED_BUILDS = ("smoke_build", "lift_release", "hand_assets", "object_assets", "debias_objects")
# Files whose units xdist starts first, longest first (docs/benchmarks.md "Test suite"): the
# SLURM run with the smoke build, then the test_generate, stale-only and MuJoCo builds.
START_FIRST = ("tests/dag/test_slurm.py", "tests/dag/test_generate.py", "tests/dag/test_dag.py",
               "tests/dag/test_mujoco_release.py")
MAX_WORKERS = 4  # -n auto's cap: past it the longest unit bounds the wall time, and each worker holds torch


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: a worker per core this process may run on (``os.cpu_count()`` where the system
    cannot say), at most MAX_WORKERS, none on one core; ``$PYTEST_XDIST_AUTO_NUM_WORKERS`` (xdist's
    own) wins."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return auto_workers(usable, MAX_WORKERS)


@pytest.hookimpl(tryfirst=True)  # before xdist reads the xdist_group marks into the node ids
def pytest_collection_modifyitems(config, items):
    if distributed(config):
        assign_units(items, SHARED_BUILDS, START_FIRST)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


NOT_BUILT: dict[str, dict[str, str]] = {}  # backend -> {protocol call: why it is not built}; every call is built now
SLOW_ON_CPU = {"mjwarp"}  # backends that step ~100x slower on a CPU than their GPU: their cases are slow


def _cuda() -> bool:
    """A CUDA GPU (asked through torch: initialising warp here would fix its kernel cache folder)."""
    import torch

    return torch.cuda.is_available()


def _backend_params() -> list:
    """available_backends(), a backend of SLOW_ON_CPU marked slow when there is no GPU."""
    slow = SLOW_ON_CPU & set(available_backends())
    cuda = _cuda() if slow else False
    return [pytest.param(b, marks=pytest.mark.slow) if b in slow and not cuda else b for b in available_backends()]


@pytest.fixture
def skip_unbuilt():
    """``skip_unbuilt(backend, call)``: skip a backend-parametrised test whose backend raises
    NotImplementedError for ``call`` (listed in NOT_BUILT, so a built call cannot hide behind a skip)."""

    def skip(backend: str, call: str) -> None:
        reason = NOT_BUILT.get(backend, {}).get(call)
        if reason:
            pytest.skip(f"{backend}: {reason}")

    return skip


@pytest.fixture(params=_backend_params())
def backend(request) -> str:
    """Every registered physics backend's name (dexdata.physics): a task test that takes it runs
    on each backend, so a new backend reuses the tests."""
    return request.param


@pytest.fixture
def mesh_dir(tmp_path: Path) -> Path:
    """A mesh_dir source: two good objects (one file, one sub-folder) and broken files."""
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(d / "block.stl")
    sub = d / "can"
    sub.mkdir()
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(sub / "can.obj")
    (d / "empty.obj").write_text("")
    (d / "garbage.obj").write_text("this is not a mesh\nat all\n")
    v = np.array(trimesh.creation.box().vertices)
    v[0, 0] = np.nan
    faces = trimesh.creation.box().faces
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (d / "nan.obj").write_text("\n".join(lines) + "\n")
    return d


@pytest.fixture(scope="session")
def lift_release(tmp_path_factory) -> dict:
    """The benchmark environments' small release (``tests/_small_release.py``: three scripted Inspire
    lifts of two cylinders, labelled by the real SAPIEN filter), built once per session for the
    envs, policy and benchmark-DAG tests. Read it, never write into it (copy it to break it)."""
    from _small_release import make_lift_release

    return make_lift_release(tmp_path_factory.mktemp("lift-release"))


@pytest.fixture(scope="session")
def hand_assets(tmp_path_factory):
    """Build a configured hand's asset folders once per session: ``hand_assets("inspire")``."""
    from dexdata.config import REPO_ROOT as root
    from dexdata.config import load_config
    from dexdata.hands import stage as hand_stage
    cfg = load_config()
    cache: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in cache:
            d = tmp_path_factory.mktemp(f"hand-{name}")
            hand_stage.build_hand_model(name, cfg["hands"]["registry"][name], root, d / "model")
            hand_stage.build_hand_spheres(d / "model", {**cfg["hands"]["spheres"], "surface_samples": 2048}, 0,
                                     d / "spheres")
            hand_stage.build_hand_contacts(d / "model", cfg["hands"]["contacts"], 0, d / "contacts")
            cache[name] = d
        return cache[name]

    return get


@pytest.fixture(scope="session")
def object_assets(tmp_path_factory):
    """Procedural objects through every asset step, once per session: ``object_assets()`` ->
    the work folder (its ``assets/objects/<id>`` folders, index tables under ``assets/``)."""
    from dexdata import paths
    from dexdata.assets import stage as asset_stage
    from dexdata.assets.stable import check_object_poses
    from dexdata.assets.index import build_index
    from dexdata.objects.sources import enumerate_objects
    from dexdata.config import load_config

    cfg = load_config()
    obj = cfg["objects"]
    work = tmp_path_factory.mktemp("work")
    specs = enumerate_objects({"sources": [{"type": "procedural", "name": "t", "count": 2,
                                            "families": ["box", "cylinder"]}]}, 0, work)
    coacd = {**obj["coacd"], "preprocess_resolution": 30, "resolution": 1000, "mcts_iterations": 40,
             "mcts_nodes": 10, "mcts_max_depth": 2, "max_convex_hull": 8}
    scales = [0.08, 0.12]
    dirs = []
    for s in specs:
        d = paths.work_path(work, paths.OBJECT_DIR, object_id=s.object_id)
        asset_stage.prepare_object(s, obj["repair"], d / "prepared")
        asset_stage.decompose_object(d / "prepared", coacd, 0, d / "coacd")
        asset_stage.sample_object_points(d / "prepared", {"num_points": 256, "oversample": 4}, 0, d / "points")
        check_object_poses(d / "prepared", d / "coacd", scales, obj["stable_poses"], obj["sim"], d / "stable")
        dirs.append(d)
    build_index(dirs, work, scales, 0.2, 500.0, paths.work_path(work, paths.OBJECTS_INDEX),
                paths.work_path(work, paths.OBJECT_REJECTS), paths.work_path(work, paths.STABLE_POSES))
    return lambda: work
