"""environments/offline.py (issue #15): build parts, verify them, install them with no index.

The first tests pack synthetic wheels (no network); the last one downloads two small real wheels
(absl-py, etils) and is skipped, with the reason, when the package index is unreachable.
"""

import base64
import csv
import hashlib
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

OFFLINE = Path(__file__).resolve().parents[3] / "environments" / "offline.py"


def _offline(*args, python=sys.executable, check=True):
    r = subprocess.run([str(python), str(OFFLINE), *map(str, args)], capture_output=True, text=True,
                       timeout=600)
    if check and r.returncode != 0:
        raise AssertionError(f"offline.py {args[0]} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def _wheel(folder: Path, name: str, body: str) -> Path:
    """A minimal valid pure-Python wheel with module `name` (RECORD with sha256 hashes)."""
    files = {f"{name}/__init__.py": body.encode(),
             f"{name}-0.1.dist-info/METADATA": f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n".encode(),
             f"{name}-0.1.dist-info/WHEEL": b"Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n"}
    record = io.StringIO()
    w = csv.writer(record, lineterminator="\n")
    for path, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        w.writerow([path, f"sha256={digest}", len(data)])
    w.writerow([f"{name}-0.1.dist-info/RECORD", "", ""])
    files[f"{name}-0.1.dist-info/RECORD"] = record.getvalue().encode()
    whl = folder / f"{name}-0.1-py3-none-any.whl"
    with zipfile.ZipFile(whl, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, data in files.items():
            zf.writestr(path, data)
    return whl


def _venv(path: Path) -> Path:
    subprocess.run([sys.executable, "-m", "venv", str(path)], check=True, timeout=300)
    return path / "bin" / "python"


@pytest.fixture
def built(tmp_path):
    """Two synthetic wheels (one ~0.6 MB of compressible text, one tiny) in parts of <= 50 kB."""
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    lines = "".join(f"ROW_{i} = {i * i!r}  # payload line {i}\n" for i in range(20000))
    _wheel(wheels, "probe_big", lines + "VALUE = 42\n")
    _wheel(wheels, "probe_small", "VALUE = 'small'\n")
    out = tmp_path / "parts"
    _offline("build", "--set", "none", "--wheel-dir", wheels, "--out", out, "--part-mb", "0.05",
             "--recompress-mb", "0.05", "--xz-level", "6")
    return out


def test_build_splits_into_verified_parts(built):
    m = json.loads((built / "manifest.json").read_text())
    assert len(m["parts"]) >= 2
    joined = b"".join((built / p["name"]).read_bytes() for p in m["parts"])
    assert hashlib.sha256(joined).hexdigest() == m["archive"]["sha256"]
    for p in m["parts"]:
        data = (built / p["name"]).read_bytes()
        assert len(data) == p["size"] <= 50_000
        assert hashlib.sha256(data).hexdigest() == p["sha256"]
    stored = {w["name"]: w["stored"] for w in m["wheels"]}
    assert stored == {"probe-big": "xz", "probe-small": "whl"}
    assert "install --parts" in m["install"]


def test_install_into_fresh_venv_without_index(built, tmp_path):
    py = _venv(tmp_path / "venv")
    r = _offline("install", "--parts", built, python=py)
    assert "installed 2 wheels" in r.stdout
    out = subprocess.run([str(py), "-c", "import probe_big, probe_small; print(probe_big.VALUE, probe_small.VALUE)"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["42", "small"]
    again = _offline("install", "--parts", built, python=py)
    assert "already installed" in again.stdout


def test_install_into_target_folder_and_stage(built, tmp_path):
    # the lent-machine pattern: each call carries the manifest and one part
    m = json.loads((built / "manifest.json").read_text())
    stage = tmp_path / "stage"
    names = [p["name"] for p in m["parts"]]
    for name in names[:-1]:
        call = tmp_path / f"call_{name}"
        call.mkdir()
        (call / "manifest.json").write_bytes((built / "manifest.json").read_bytes())
        (call / name).write_bytes((built / name).read_bytes())
        r = _offline("stage", call, "--stage", stage)
        assert f"staged {name}" in r.stdout
    last = tmp_path / "last"
    last.mkdir()
    (last / "manifest.json").write_bytes((built / "manifest.json").read_bytes())
    (last / names[-1]).write_bytes((built / names[-1]).read_bytes())
    target = tmp_path / "site"
    r = _offline("install", "--parts", stage, last, "--target", target)
    assert f"export PYTHONPATH={target}" in r.stdout
    out = subprocess.run([sys.executable, "-c", "import probe_big; print(probe_big.VALUE)"], capture_output=True,
                         text=True, check=True, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "42"
    assert "already installed" in _offline("install", "--parts", stage, last, "--target", target).stdout


def test_missing_and_corrupt_parts_are_named(built, tmp_path):
    m = json.loads((built / "manifest.json").read_text())
    first, second = m["parts"][0]["name"], m["parts"][1]["name"]
    (built / second).unlink()
    r = _offline("install", "--parts", built, "--target", tmp_path / "a", check=False)
    assert r.returncode == 2
    assert f"missing part(s): {second}" in r.stderr
    data = bytearray((built / first).read_bytes())
    data[100] ^= 0xFF
    (built / first).write_bytes(bytes(data))
    r = _offline("install", "--parts", built, "--target", tmp_path / "b", check=False)
    assert r.returncode == 2
    assert f"corrupt part {first}" in r.stderr and "sha256" in r.stderr
    assert f"missing part(s): {second}" in r.stderr
    (built / first).write_bytes(b"short")
    r = _offline("install", "--parts", built, "--target", tmp_path / "c", check=False)
    assert f"corrupt part {first}" in r.stderr and "5 bytes" in r.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.network
def test_real_download_splits_and_installs_offline(tmp_path):
    probe = subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--retries", "1", "--timeout", "20", "-d",
                            str(tmp_path / "probe"), "absl-py==2.5.1"], capture_output=True, text=True, timeout=180)
    if probe.returncode != 0:
        pytest.skip("package index unreachable: " + (probe.stderr.strip().splitlines() or ["?"])[-1])
    out = tmp_path / "parts"
    v = f"{sys.version_info.major}.{sys.version_info.minor}"
    # scipy (and numpy, its dependency) are resolved but excluded: the default --have list
    _offline("build", "--set", "none", "--pkg", "absl-py==2.5.1", "--pkg", "etils==1.15.0", "--pkg",
             "scipy==1.17.1", "--python-version", v, "--out", out, "--part-mb", "0.1", "--recompress-mb", "0.1")
    m = json.loads((out / "manifest.json").read_text())
    assert sorted(w["name"] for w in m["wheels"]) == ["absl-py", "etils"]
    assert {"numpy", "scipy"} <= set(m["excluded"])
    assert len(m["parts"]) >= 2
    py = _venv(tmp_path / "venv")
    _offline("install", "--parts", out, python=py)
    r = subprocess.run([str(py), "-c", "import absl.flags, etils; print('ok')"], capture_output=True, text=True)
    assert r.stdout.strip() == "ok", r.stderr
