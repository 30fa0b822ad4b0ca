"""The physics engines' options from the config (``simulate.mujoco``): the schema's defaults are
:class:`MujocoParams`' defaults, a mapping becomes the backend's parameters and reaches the compiled
model, only the engines a job runs get an entry, and bad keys are named."""

from __future__ import annotations

import copy
from dataclasses import fields

import pytest
import trimesh

from dexdata.config import check_config, load_config
from dexdata.errors import ConfigError
from dexdata.physics import RolloutParams, SimParams, engine_options, make_backend

mujoco = pytest.importorskip("mujoco")

from dexdata.physics.mujoco import model as mjm  # noqa: E402
from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams, as_mujoco_params  # noqa: E402


def test_the_configs_defaults_are_the_backends_defaults():
    cfg = load_config()["simulate"]["mujoco"]
    assert as_mujoco_params(cfg) == MujocoParams() == DEFAULT_MUJOCO
    assert sorted(cfg) == sorted(f.name for f in fields(MujocoParams))


def test_a_mapping_becomes_the_parameters_and_bad_keys_are_named():
    mp = as_mujoco_params({"substeps": 8, "solref": [0.0025, 2.0]})
    assert mp.substeps == 8 and mp.solref == (0.0025, 2.0) and mp.condim == MujocoParams().condim
    assert as_mujoco_params(None) is DEFAULT_MUJOCO and as_mujoco_params(mp) is mp
    with pytest.raises(ValueError, match=r"unknown keys \['substep'\].*substeps"):
        as_mujoco_params({"substep": 8})
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        as_mujoco_params({"substeps": 0})
    with pytest.raises(ValueError, match="mapping"):
        as_mujoco_params([32])


def test_only_the_engines_in_use_get_options():
    m = {"substeps": 8}
    assert engine_options(["sapien"], m) == {}
    assert engine_options(["sapien", "mujoco"], m) == {"mujoco": {"mujoco": m}}
    assert engine_options(["mjwarp", "mujoco", "mjwarp"], m) == {"mjwarp": {"mujoco": m}, "mujoco": {"mujoco": m}}
    with pytest.raises(ValueError, match=r"unknown physics backends \['bullet'\]"):
        make_backend("sapien", {"bullet": {}})


@pytest.mark.physics
def test_the_options_reach_the_compiled_model(hand_assets):
    options = engine_options(["mujoco"], {"substeps": 5, "solref": [0.004, 1.0], "condim": 3})
    backend = make_backend("mujoco", options)
    sim = backend.rollout_simulator(hand_assets("inspire") / "model", RolloutParams(), SimParams())
    assert sim.mj == MujocoParams(substeps=5, solref=(0.004, 1.0), condim=3)
    m = mjm.compile_spec(sim.build_spec([trimesh.creation.box((0.04, 0.04, 0.04)).vertices]), "test")
    assert m.opt.timestep == pytest.approx(SimParams().timestep_s / 5)
    assert (m.geom_condim == 3).all() and m.geom_solref[:, 0] == pytest.approx(0.004)
    # an engine without an entry: the defaults
    assert make_backend("mujoco", {}).mujoco == DEFAULT_MUJOCO


def test_a_bad_config_value_is_named(repo_root):
    cfg = copy.deepcopy(load_config())
    cfg["simulate"]["mujoco"]["substeps"] = 0
    with pytest.raises(ConfigError, match="simulate.*mujoco.*substeps"):
        check_config(cfg, base_dir=repo_root)
    cfg["simulate"]["mujoco"] = {"solref": [0.001]}
    with pytest.raises(ConfigError, match="solref"):
        check_config(cfg, base_dir=repo_root)
