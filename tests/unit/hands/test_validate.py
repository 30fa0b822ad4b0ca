"""Hand descriptions are checked before any job (issue #13): `dexdata config check` (the function and
the CLI) reports each broken description with its file, element and reason; ``sim.urdf`` no longer
replaces a negative mass or a zero inertia silently."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh
import yaml

from dexdata import cli
from dexdata.config import DEFAULT_CONFIG_PATH, check_config, hand_rejects, load_yaml
from dexdata.errors import ConfigError, HandDescriptionError
from dexdata.hands import stage as hand_stage
from dexdata.hands.index import build_hands_index
from dexdata.hands.registry import HandSpec, builtin_hand_entries
from dexdata.hands.schema import HAND_REJECTS
from dexdata.hands.sim_urdf import write_sim_urdf
from dexdata.hands.urdf import parse_urdf
from dexdata.hands.validate import check_hand, check_hands, massless_links

TOY = """<robot name="toy">
  <link name="base">
    <inertial><mass value="0.3"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision>
  </link>
  <link name="f1">
    <inertial><mass value="{f1_mass}"/><inertia ixx="{f1_i}" iyy="{f1_i}" izz="{f1_i}" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="meshes/f1.stl"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="f1"/>
    <origin xyz="{j1_xyz}" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="{j1_lower}" upper="{j1_upper}" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="{j2_parent}"/><child link="tip"/>
    <origin xyz="0 0 0.04"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>
  </joint>
  {extra}
</robot>
"""
GOOD = dict(f1_mass="0.05", f1_i="2e-6", j1_xyz="0 0 0.02", j1_lower="0", j1_upper="1.5", j2_parent="f1", extra="")

# defect -> (the toy's fields, the element and the reason the message must name)
DEFECTS = {
    "joint loop": (dict(extra='<joint name="j3" type="fixed"><parent link="tip"/><child link="base"/></joint>'),
                   "'j3'", "form a loop"),
    "missing parent link": (dict(j2_parent="f9"), "joint 'j2'", "parent link 'f9' does not exist"),
    "missing mesh": ({}, "link 'f1'", "mesh file 'meshes/f1.stl' not found"),
    "inverted limits": (dict(j1_lower="1.0", j1_upper="-1.0"), "joint 'j1'", "limit lower 1.0 > upper -1.0"),
    "NaN origin": (dict(j1_xyz="0 nan 0.02"), "joint 'j1'", "non-finite value"),
    "negative mass": (dict(f1_mass="-0.05"), "link 'f1'", "negative mass -0.05 kg"),
    "zero inertia": (dict(f1_i="0"), "link 'f1'", "zero inertia"),
}


def toy_hand(folder: Path, defect: str | None = None) -> Path:
    """The toy hand's URDF (base -> f1 (a mesh) -> tip) in ``folder``, with one defect of DEFECTS."""
    folder.mkdir(parents=True, exist_ok=True)
    fields = dict(GOOD, **(DEFECTS[defect][0] if defect else {}))
    (folder / "meshes").mkdir(exist_ok=True)
    if defect != "missing mesh":
        trimesh.creation.box((0.02, 0.02, 0.04)).export(folder / "meshes" / "f1.stl")
    urdf = folder / "toy.urdf"
    urdf.write_text(TOY.format(**fields))
    return urdf


def toy_entry(urdf: Path) -> dict:
    return {"description": str(urdf), "format": "urdf", "root_link": "base", "actuated": ["j1", "j2"],
            "fingertips": ["tip"], "palm_link": "base", "thumb_tip": "tip", "middle_tip": "tip", "license": "test"}


def overlay(tmp_path: Path, urdf: Path, on_invalid: str = "stop", build=("toy",)) -> Path:
    """A --configfile overlay building the toy hand (and ``build``'s others)."""
    p = tmp_path / "overlay.yaml"
    p.write_text(yaml.safe_dump({"hands": {"build": list(build), "on_invalid": on_invalid,
                                           "registry": {"toy": toy_entry(urdf)}}}))
    return p


def _cfg(urdf: Path, **hands) -> dict:
    cfg = load_yaml(DEFAULT_CONFIG_PATH)
    cfg = copy.deepcopy(cfg)
    cfg["hands"]["registry"]["toy"] = toy_entry(urdf)
    cfg["hands"]["build"] = ["toy"]
    cfg["hands"].update(hands)
    return cfg


def test_the_toy_and_the_shipped_hands_are_valid(tmp_path, repo_root):
    urdf = toy_hand(tmp_path / "good")
    check = check_hand(HandSpec.from_config("toy", toy_entry(urdf)))
    assert check.ok and not check.warnings, check.errors
    assert massless_links(check.model) == ["tip"]
    checks = check_hands({"build": list(builtin_hand_entries()), "registry": builtin_hand_entries()}, repo_root)
    assert all(c.ok for c in checks.values()), {n: c.errors for n, c in checks.items()}
    # ManiSkill's Ability and Allegro inertias break the triangle inequality: a warning, not an error
    assert checks["ability"].warnings and "triangle inequality" in checks["ability"].warnings[0]


@pytest.mark.parametrize("defect", list(DEFECTS))
def test_config_check_names_file_element_and_reason(tmp_path, repo_root, defect):
    urdf = toy_hand(tmp_path / "hand", defect)
    _, element, reason = DEFECTS[defect]
    with pytest.raises(ConfigError) as e:
        check_config(_cfg(urdf), base_dir=repo_root)
    msg = str(e.value)
    assert "hands.build: hand 'toy' cannot be built" in msg
    assert str(urdf) in msg and element in msg and reason in msg, msg
    assert "hands.on_invalid: stop" in msg


@pytest.mark.parametrize("defect", ["joint loop", "negative mass"])
def test_dexdata_config_check_cli_reports_the_reason(tmp_path, capsys, defect):
    urdf = toy_hand(tmp_path / "hand", defect)
    _, element, reason = DEFECTS[defect]
    assert cli.main(["config", "check", str(overlay(tmp_path, urdf))]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(urdf) in err and element in err and reason in err, err


def test_dexdata_config_check_command_line(tmp_path):
    urdf = toy_hand(tmp_path / "hand", "missing parent link")
    run = subprocess.run([sys.executable, "-m", "dexdata.cli", "config", "check", str(overlay(tmp_path, urdf))],
                         capture_output=True, text=True)
    assert run.returncode == 1
    assert str(urdf) in run.stderr and "joint 'j2': parent link 'f9' does not exist" in run.stderr, run.stderr


def test_on_invalid_skip_reports_instead_of_failing(tmp_path, capsys, repo_root):
    urdf = toy_hand(tmp_path / "hand", "inverted limits")
    cfg = _cfg(urdf, on_invalid="skip", build=["toy", "inspire"])
    check_config(cfg, base_dir=repo_root)  # no error: the hand is skipped
    rejects = hand_rejects(cfg, repo_root)
    assert list(rejects) == ["toy"] and "limit lower 1.0 > upper -1.0" in rejects["toy"]["reason"]
    assert cli.main(["config", "check", str(overlay(tmp_path, urdf, "skip", ("toy", "inspire")))]) == 0
    out = capsys.readouterr()
    assert "1 hand(s) to build, 1 skipped: toy" in out.out and "joint 'j1'" in out.err
    with pytest.raises(ConfigError, match="no hand of hands.build can be built"):
        hand_rejects(_cfg(urdf, on_invalid="skip"), repo_root)


def test_hands_index_writes_the_rejects(tmp_path):
    out, rejects = tmp_path / "hands.parquet", tmp_path / "hand_rejects.parquet"
    n = build_hands_index([], {}, [], [], [], out, {"toy": {"description": "x.urdf", "reason": "bad"}},
                          rejects)
    import pyarrow.parquet as pq

    table = pq.read_table(rejects)
    assert n == 0 and table.schema.equals(HAND_REJECTS, check_metadata=False)
    assert table.to_pylist() == [{"hand": "toy", "description": "x.urdf", "stage": "validate", "reason": "bad"}]


@pytest.mark.parametrize("defect", ["negative mass", "zero inertia"])
def test_sim_urdf_rejects_what_it_used_to_replace(tmp_path, defect):
    urdf = toy_hand(tmp_path / "hand", defect)
    model = parse_urdf(urdf)
    with pytest.raises(HandDescriptionError, match="link 'f1'"):
        write_sim_urdf(model, tmp_path / "sim.urdf", floating=False)
    with pytest.raises(HandDescriptionError, match=DEFECTS[defect][2]):
        hand_stage.build_hand_model("toy", toy_entry(urdf), tmp_path, tmp_path / "model")
    assert not (tmp_path / "model").exists()


def test_hand_model_records_massless_links(tmp_path):
    urdf = toy_hand(tmp_path / "hand")
    hand_stage.build_hand_model("toy", toy_entry(urdf), tmp_path, tmp_path / "model")
    info = yaml.safe_load((tmp_path / "model" / "model.json").read_text())
    assert info["massless_links"] == ["tip"] and info["warnings"] == []
