"""environments/work_bundle.py (issue #15 item 3): a built asset stage carried to another machine.

A synthetic hand package (a URDF and a mesh, found through PYTHONPATH) and a work folder whose model
files and hands table name them by absolute path: packed, unpacked elsewhere with other package and
work folders, the paths rewritten and every mtime kept. The end-to-end run of a real asset stage
carried and the DAG resumed from it is tests/unit/core/test_gpu_dag_kit.py.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parents[3]
BUNDLE = REPO / "environments" / "work_bundle.py"
OLD_MTIME_NS = 1_700_000_000_000_000_000


def _bundle(*args, pythonpath=(), check=True):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, pythonpath), str(REPO / "src")])}
    r = subprocess.run([sys.executable, str(BUNDLE), *map(str, args)], capture_output=True, text=True, env=env,
                       timeout=300)
    if check and r.returncode != 0:
        raise AssertionError(f"work_bundle {args[0]} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def _built(tmp_path):
    """A package `probehand` (hand.urdf naming mesh.obj) and a work folder built against it."""
    site = tmp_path / "build-site"
    pkg = site / "probehand" / "robot"
    pkg.mkdir(parents=True)
    (pkg / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (pkg / "hand.urdf").write_text('<robot name="p"><link name="a"><collision><geometry>'
                                   '<mesh filename="mesh.obj"/></geometry></collision></link></robot>\n')
    (site / "probehand" / "unrelated.bin").write_bytes(b"\0" * 1000)  # not named: not carried
    work = tmp_path / "build-work"
    model = work / "assets" / "hands" / "probe" / "model"
    model.mkdir(parents=True)
    (model / "model.json").write_text(json.dumps({
        "name": "probe", "entry": {"description": "package://probehand/robot/hand.urdf"},
        "source_path": str(pkg / "hand.urdf"), "base_dir": str(REPO)}))
    (model / "sim.urdf").write_text(f'<robot><link name="a"><collision><geometry><mesh filename="{pkg / "mesh.obj"}"/>'
                                    '</geometry></collision></link></robot>\n')
    (model / ".snakemake_timestamp").write_text("")
    pq.write_table(pa.table({"hand": ["probe"], "description": [str(pkg / "hand.urdf")], "dof": [3]}),
                   work / "assets" / "hands.parquet")
    (work / "cache" / "warp").mkdir(parents=True)
    (work / "cache" / "warp" / "kernel.o").write_bytes(b"compiled")
    for p in sorted(work.rglob("*"), reverse=True):
        os.utime(p, ns=(OLD_MTIME_NS, OLD_MTIME_NS))
    return site, pkg, work


def test_pack_and_unpack_relocate_paths_and_keep_mtimes(tmp_path):
    site, pkg, work = _built(tmp_path)
    archive = tmp_path / "assets.tar.xz"
    r = _bundle("pack", "--workdir", work, "--out", archive, pythonpath=[site])
    assert "kernel cache left out" in r.stdout and "probehand" in r.stdout
    target, pkgs = tmp_path / "there" / "data" / "work", tmp_path / "there" / "packages"  # (no data/ there yet)
    r = _bundle("unpack", archive, "--packages", pkgs, "--workdir", target)
    assert f"export PYTHONPATH={pkgs.resolve()}" in r.stdout
    new_pkg = pkgs.resolve() / "probehand" / "robot"
    assert (new_pkg / "hand.urdf").is_file() and (new_pkg / "mesh.obj").is_file()
    assert not (pkgs / "probehand" / "unrelated.bin").exists()
    assert not (target / "cache").exists()
    model = target / "assets" / "hands" / "probe" / "model"
    info = json.loads((model / "model.json").read_text())
    assert info["source_path"] == str(new_pkg / "hand.urdf")
    assert f'filename="{new_pkg / "mesh.obj"}"' in (model / "sim.urdf").read_text()
    hands = pq.read_table(target / "assets" / "hands.parquet")
    assert hands.column("description").to_pylist() == [str(new_pkg / "hand.urdf")]
    assert hands.column("dof").to_pylist() == [3]
    # every file and folder keeps the build's mtime: Snakemake sees no output newer than before
    for p in [model, model / "model.json", model / "sim.urdf", model / ".snakemake_timestamp",
              target / "assets" / "hands.parquet"]:
        assert p.stat().st_mtime_ns == OLD_MTIME_NS, p
    marker = json.loads((target / ".work_bundle.json").read_text())
    assert sorted(marker["rewritten"]) == ["assets/hands.parquet", "assets/hands/probe/model/model.json",
                                           "assets/hands/probe/model/sim.urdf"]
    # the package folder resolves package://probehand without the package installed
    probe = subprocess.run([sys.executable, "-c", "from dexdata.hands.registry import resolve_description; "
                            "print(resolve_description('package://probehand/robot/hand.urdf'))"],
                           capture_output=True, text=True, env={**os.environ, "PYTHONPATH": f"{pkgs}:{REPO / 'src'}"})
    assert probe.stdout.strip() == str(new_pkg / "hand.urdf"), probe.stderr
    assert "already unpacked" in _bundle("unpack", archive, "--packages", pkgs, "--workdir", target).stdout


def test_unpack_refuses_a_full_work_folder_and_a_foreign_archive(tmp_path):
    site, pkg, work = _built(tmp_path)
    archive = tmp_path / "assets.tar.xz"
    _bundle("pack", "--workdir", work, "--out", archive, pythonpath=[site])
    full = tmp_path / "full"
    (full / "seed").mkdir(parents=True)
    r = _bundle("unpack", archive, "--packages", tmp_path / "p", "--workdir", full, check=False)
    assert r.returncode == 2 and f"{full}: the work folder exists and holds files" in r.stderr
    foreign = tmp_path / "foreign.tar.xz"
    subprocess.run(["tar", "cJf", str(foreign), "-C", str(tmp_path), "build-site"], check=True)
    r = _bundle("unpack", foreign, "--packages", tmp_path / "p", "--workdir", tmp_path / "w", check=False)
    assert r.returncode == 2 and f"{foreign}: no bundle.json (not a work bundle)" in r.stderr
    r = _bundle("unpack", tmp_path / "none.tar.xz", "--packages", tmp_path / "p", check=False)
    assert r.returncode == 2 and "none.tar.xz: no such bundle" in r.stderr


def test_pack_names_a_missing_hand_file(tmp_path):
    site, pkg, work = _built(tmp_path)
    (pkg / "mesh.obj").unlink()
    r = _bundle("pack", "--workdir", work, "--out", tmp_path / "a.tar.xz", pythonpath=[site], check=False)
    assert r.returncode == 2
    assert f"names {pkg / 'mesh.obj'}, which does not exist" in r.stderr
    r = _bundle("pack", "--workdir", tmp_path / "empty", "--out", tmp_path / "b.tar.xz", check=False)
    assert r.returncode == 2 and "no assets/ folder" in r.stderr
