"""environments/check.py, the gate that makes a second environments/install.sh a no-op: it names
every pin that is missing or at another version, and a dexdata not installed from the checkout."""

from __future__ import annotations

import importlib.metadata as metadata
import json
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
_spec = importlib.util.spec_from_file_location("env_check", REPO / "environments" / "check.py")
check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check)


def _installed_dexdata_repo() -> Path:
    url = metadata.distribution("dexdata").read_text("direct_url.json")
    return Path(json.loads(url)["url"].removeprefix("file://"))


def test_installed_pins_pass_and_others_are_named(tmp_path):
    req = tmp_path / "requirements.txt"
    pyyaml = metadata.version("PyYAML")
    req.write_text(f"# comment\nPyYAML=={pyyaml}\n\nnumpy==0.0.1  # an old numpy\nno-such-dist-xyz==1.0\n")
    found = check.problems(req, _installed_dexdata_repo(), skip_torch=False)
    assert found == [f"numpy==0.0.1: {metadata.version('numpy')} installed", "no-such-dist-xyz==1.0: not installed"]
    assert check.problems(req, tmp_path, skip_torch=False)[-1].endswith(f"not editable from {tmp_path.resolve()}")


def test_torch_local_versions_match_their_pin_and_skip_leaves_torch_out(tmp_path):
    req = tmp_path / "requirements.txt"
    torch = metadata.version("torch")  # e.g. 2.13.0+cpu
    req.write_text(f"torch=={torch.split('+')[0]}\n")
    assert check.problems(req, _installed_dexdata_repo(), skip_torch=False) == []
    req.write_text("torch==0.1\n")
    assert check.problems(req, _installed_dexdata_repo(), skip_torch=True) == []
    assert check.problems(req, _installed_dexdata_repo(), skip_torch=False) == [f"torch==0.1: {torch} installed"]


def test_a_line_that_is_not_a_pin_is_named(tmp_path):
    req = tmp_path / "requirements.txt"
    req.write_text("numpy>=2\n")
    res = subprocess.run([sys.executable, str(REPO / "environments" / "check.py"), "--requirements", str(req)],
                         capture_output=True, text=True)
    assert res.returncode == 1 and "requirements.txt:1: not a name==version pin: 'numpy>=2'" in res.stderr


def test_the_shipped_requirements_check_fast_against_the_installed_checkout():
    start = time.perf_counter()
    res = subprocess.run([sys.executable, str(REPO / "environments" / "check.py"), "--repo",
                          str(_installed_dexdata_repo())], capture_output=True, text=True)
    assert time.perf_counter() - start < 5
    assert res.returncode == 0 and res.stdout.strip() == "everything install.sh installs is installed", res.stdout
