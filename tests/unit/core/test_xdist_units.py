"""How the suite is split over pytest-xdist's workers (tests/_xdist_units.py), on a small suite of
its own run by real xdist in two worker processes: the files that take a shared session build
(directly or through another fixture) run on one worker, so the build is made once; each other
file on one worker, so its module fixture is made once; the units of ``first`` start first; the
run's shared folder is one folder for both workers. And ``-n auto``'s worker count."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from _xdist_units import auto_workers

TESTS = Path(__file__).resolve().parents[2]

CONFTEST = '''
import os
from pathlib import Path

import pytest

from _xdist_units import assign_units, distributed, run_shared_dir

LOG = Path(os.environ["UNITS_LOG"])


def record(line):
    with LOG.open("a") as f:
        f.write(f"{os.environ.get('PYTEST_XDIST_WORKER', 'main')} {line}\\n")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    if distributed(config):
        assign_units(items, ("shared_build",), ("test_d.py",))


@pytest.fixture(scope="session")
def shared_build():
    record("build")


@pytest.fixture(scope="session")
def through(shared_build):
    return shared_build


@pytest.fixture(scope="module")
def module_build(request):
    record(f"module {request.module.__name__}")


@pytest.fixture(scope="session")
def shared_dir(request, tmp_path_factory):
    return run_shared_dir(request.config, tmp_path_factory, "kernels")


@pytest.fixture(autouse=True)
def ran(request, shared_dir):
    record(f"run {request.node.nodeid.split('@')[0]} {shared_dir}")
'''

FILES = {
    "test_a.py": "import time\n" + "".join(f"def test_a{i}(shared_build):\n    time.sleep(0.2)\n" for i in range(3)),
    "test_b.py": "import time\n" + "".join(f"def test_b{i}(through):\n    time.sleep(0.2)\n" for i in range(3)),
    "test_c.py": "import time\n" + "".join(f"def test_c{i}(module_build):\n    time.sleep(0.2)\n" for i in range(4)),
    "test_d.py": "import time\n" + "".join(f"def test_d{i}(module_build):\n    time.sleep(0.2)\n" for i in range(2)),
    "test_e.py": "import time\n" + "".join(f"def test_e{i}():\n    time.sleep(0.2)\n" for i in range(4)),
}


def _run_suite(tmp_path: Path, *args: str) -> list[list[str]]:
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "pytest.ini").write_text("[pytest]\n")
    (suite / "conftest.py").write_text(CONFTEST)
    for name, text in FILES.items():
        (suite / name).write_text(text)
    log = tmp_path / "units.log"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_XDIST_")}  # this run's own workers
    env = {**env, "UNITS_LOG": str(log), "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--basetemp",
                          str(tmp_path / "base"), *args], cwd=suite, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    return [line.split() for line in log.read_text().splitlines()]


def test_two_workers_build_each_shared_and_module_fixture_once_and_start_the_first_unit_first(tmp_path):
    lines = _run_suite(tmp_path, "-n", "2", "--dist", "loadgroup", "--no-loadscope-reorder")
    runs = [(w, nodeid, folder) for w, kind, *rest in lines if kind == "run" for nodeid, folder in [rest]]
    assert len(runs) == 16 and {w for w, _, _ in runs} == {"gw0", "gw1"}, runs
    builds = [w for w, kind, *_ in lines if kind == "build"]
    assert len(builds) == 1, lines  # test_a and test_b share it: one worker, one build
    assert {w for w, n, _ in runs if n.startswith(("test_a.py", "test_b.py"))} == set(builds)
    modules = sorted(rest[0] for w, kind, *rest in lines if kind == "module")
    assert modules == ["test_c", "test_d"], lines  # each file on one worker: its module fixture once
    for f in ("test_c.py", "test_d.py", "test_e.py"):
        assert len({w for w, n, _ in runs if n.startswith(f)}) == 1, (f, runs)
    d_worker = next(w for w, n, _ in runs if n.startswith("test_d.py"))
    assert next(n for w, n, _ in runs if w == d_worker).startswith("test_d.py"), runs  # first of its worker
    folders = {folder for _, _, folder in runs}
    assert len(folders) == 1 and Path(folders.pop()) == tmp_path / "base" / "kernels", runs


def test_without_workers_nothing_is_grouped_or_moved(tmp_path):
    lines = _run_suite(tmp_path, "-n", "0")
    runs = [rest[0] for w, kind, *rest in lines if kind == "run"]
    assert runs == [f"{f}::test_{f[5]}{i}" for f, n in (("test_a.py", 3), ("test_b.py", 3), ("test_c.py", 4),
                                                         ("test_d.py", 2), ("test_e.py", 4)) for i in range(n)]
    assert {w for w, *_ in lines} == {"main"}
    folders = {rest[1] for w, kind, *rest in lines if kind == "run"}
    assert len(folders) == 1 and Path(folders.pop()).parent == tmp_path / "base"  # the session's own new folder


@pytest.mark.parametrize(("cores", "cap", "workers"), [(1, 4, 0), (2, 4, 2), (3, 4, 3), (16, 4, 4), (2, 1, 1)])
def test_auto_workers_is_one_per_core_capped_and_none_on_one_core(cores, cap, workers):
    assert auto_workers(cores, cap) == workers


def test_auto_workers_refuses_a_count_below_one():
    with pytest.raises(ValueError, match="cores=0"):
        auto_workers(0, 4)
