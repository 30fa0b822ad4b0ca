"""The physics package's imports: the registry and the parameters (what the Snakefile reads when it
loads, twice per SLURM job) import no torch, warp or engine; every exported name still resolves,
the heavier ones from the module ``LAZY`` names, on first access."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

import dexdata.physics as physics

HEAVY = ("torch", "warp", "trimesh", "sapien", "mujoco", "mujoco_warp", "coacd")


def _loaded_after(code: str) -> list[str]:
    """The heavy modules loaded in a fresh interpreter after ``code``."""
    probe = f"import json, sys\n{code}\nprint(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(res.stdout.splitlines()[-1])


def test_the_registry_and_the_parameters_import_no_torch_warp_or_engine():
    assert _loaded_after("import dexdata.physics.registry") == []
    assert _loaded_after("from dexdata.physics import SimParams, engine_options, engines_of, get_backend") == []


def test_a_lazy_name_imports_its_module_on_first_access():
    assert "torch" in _loaded_after("from dexdata.physics import simulate_lift")


@pytest.mark.parametrize("name", physics.__all__)
def test_every_exported_name_resolves_to_its_module_s_object(name):
    value = getattr(physics, name)
    if name in physics.LAZY:
        assert value is getattr(importlib.import_module(physics.LAZY[name]), name)
    assert name in dir(physics)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulate_lfit'"):
        physics.simulate_lfit  # noqa: B018
