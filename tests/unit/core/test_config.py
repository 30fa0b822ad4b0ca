import copy

import pytest
import yaml

from dexdata.config import (DEFAULT_CONFIG_PATH, check_config, load_config, load_yaml, merge_configs,
                            read_resolved_config, write_resolved_config)
from dexdata.errors import ConfigError


@pytest.fixture(scope="module")
def default_cfg():
    return load_yaml(DEFAULT_CONFIG_PATH)


def test_default_and_overlays_are_valid(repo_root):
    cfg = load_config()
    assert cfg["objects"]["point_cloud"]["num_points"] == 1024
    assert cfg["hands"]["build"] == ["shadow", "inspire", "ability"]
    ci = load_config(repo_root / "config" / "ci.yaml")
    assert ci["hands"]["build"] == ["inspire"]
    # mappings merge: the registry comes from the default config
    assert "shadow" in ci["hands"]["registry"]
    gpu = load_config(repo_root / "config" / "gpu.yaml")
    assert gpu["device"] == "cuda"


def _problems(cfg, repo_root):
    with pytest.raises(ConfigError) as e:
        check_config(cfg, base_dir=repo_root)
    return str(e.value)


def test_unknown_key_is_named(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["objects"]["coacd"]["treshold"] = 0.1
    msg = _problems(cfg, repo_root)
    assert "objects.coacd" in msg and "treshold" in msg


def test_wrong_type_is_named(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["objects"]["scales"] = [0.1, "big"]
    cfg["seed"] = "zero"
    msg = _problems(cfg, repo_root)
    assert "objects.scales.1" in msg and "seed" in msg
    assert "2 problem(s)" in msg


def test_source_branch_errors_are_specific(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["objects"]["sources"] = [{"type": "procedural", "name": "p", "count": 0}]
    msg = _problems(cfg, repo_root)
    assert "objects.sources.0.count" in msg
    cfg["objects"]["sources"] = [{"type": "shapenet", "name": "p"}]
    assert "unknown source type 'shapenet'" in _problems(cfg, repo_root)


def test_missing_folder_and_unknown_hand(default_cfg, repo_root, tmp_path):
    cfg = copy.deepcopy(default_cfg)
    cfg["objects"]["sources"].append({"type": "mesh_dir", "name": "mine", "path": str(tmp_path / "nope")})
    cfg["hands"]["build"] = ["inspire", "robotiq"]
    msg = _problems(cfg, repo_root)
    assert str(tmp_path / "nope") in msg and "folder not found" in msg
    assert "'robotiq'" in msg


def test_missing_hand_description_file(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["hands"]["registry"]["inspire"]["description"] = "data/hands/missing.urdf"
    msg = _problems(cfg, repo_root)
    assert "hands.registry.inspire.description" in msg and "missing.urdf" in msg


def test_unknown_family(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["objects"]["sources"][0]["families"] = ["box", "teapot"]
    assert "unknown family 'teapot'" in _problems(cfg, repo_root)


def test_a_backend_without_the_articulation_task_is_stopped_before_any_job(default_cfg, repo_root, monkeypatch):
    """A backend whose articulation task is not built (config.ARTICULATION_UNBUILT) and a config
    with articulated objects is a config error, not a failed simulate_articulation job halfway
    through the DAG; mujoco builds the task (issue #14), so it passes."""
    import dexdata.config as config_module

    cfg = copy.deepcopy(default_cfg)
    cfg.setdefault("simulate", {})["backend"] = "mujoco"
    assert check_config(cfg, base_dir=repo_root)["simulate"]["backend"] == "mujoco"
    monkeypatch.setitem(config_module.ARTICULATION_UNBUILT, "mujoco", "does not simulate articulated objects")
    msg = _problems(cfg, repo_root)
    assert "simulate.backend: 'mujoco' does not simulate articulated objects" in msg
    cfg.setdefault("articulation", {}).setdefault("objects", {})["count"] = 0
    assert check_config(cfg, base_dir=repo_root)["simulate"]["backend"] == "mujoco"


def test_an_unknown_engine_in_require_is_named(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    cfg["simulate"]["require"] = ["sapien", "bullet"]
    msg = _problems(cfg, repo_root)
    assert "simulate.require.1: 'bullet' is not one of ['mjwarp', 'mujoco', 'sapien']" in msg and "1 problem(s)" in msg
    cfg["simulate"]["require"] = "sapien"
    assert "simulate.require: 'sapien' is not of type 'array'" in _problems(cfg, repo_root)
    assert check_config(default_cfg, base_dir=repo_root)["simulate"]["require"] == []  # the default


def test_require_with_an_engine_without_the_articulation_task_is_stopped(default_cfg, repo_root, monkeypatch):
    """The check of simulate.backend applies to every engine of simulate.require (one list,
    config.ARTICULATION_UNBUILT, empty now: an entry is put in for the test): each engine labels
    every articulation trajectory."""
    import dexdata.config as config_module

    name, why = "mujoco", "does not simulate articulated objects"
    monkeypatch.setitem(config_module.ARTICULATION_UNBUILT, name, why)
    cfg = copy.deepcopy(default_cfg)
    cfg["simulate"]["require"] = ["sapien", name, name]
    msg = _problems(cfg, repo_root)
    assert f"simulate.require: {name!r} {why}" in msg and "1 problem(s)" in msg
    assert f"remove {name!r} from simulate.require" in msg
    cfg["simulate"]["backend"] = name
    assert "2 problem(s)" in _problems(cfg, repo_root)  # the backend and require, each named
    cfg["articulation"]["objects"]["count"] = 0
    assert check_config(cfg, base_dir=repo_root)["simulate"]["require"] == ["sapien", name, name]


def test_config_check_command_refuses_an_unknown_engine(default_cfg, tmp_path, capsys):
    """`dexdata config check` runs the check the Snakefile runs at its start (check_config)."""
    from dexdata.cli import main

    cfg = copy.deepcopy(default_cfg)
    cfg["simulate"]["require"] = ["bullet"]
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["config", "check", str(path)]) == 1
    assert "simulate.require.0: 'bullet' is not one of ['mjwarp', 'mujoco', 'sapien']" in capsys.readouterr().err


def test_defaults_filled(default_cfg, repo_root):
    cfg = copy.deepcopy(default_cfg)
    del cfg["objects"]["coacd"]
    out = check_config(cfg, base_dir=repo_root)
    assert out["objects"]["coacd"]["threshold"] == 0.05


def test_merge_configs():
    a = {"x": {"y": 1, "z": [1, 2]}, "k": 1}
    b = {"x": {"z": [3]}, "n": 2}
    assert merge_configs(a, b) == {"x": {"y": 1, "z": [3]}, "k": 1, "n": 2}


def test_bad_yaml_names_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("objects: [unclosed\n")
    with pytest.raises(ConfigError, match="bad.yaml"):
        load_config(p)
    assert yaml  # imported for fixtures


def test_partnet_source_must_hold_a_mobility_urdf(default_cfg, repo_root, tmp_path):
    cfg = copy.deepcopy(default_cfg)
    cfg["articulation"]["objects"]["partnet"] = [{"path": str(tmp_path / "7128")}]
    msg = _problems(cfg, repo_root)
    assert "articulation.objects.partnet.0.path" in msg and str(tmp_path / "7128") in msg
    cfg["articulation"]["objects"]["partnet"] = [{"path": str(tmp_path), "jiont": "x"}]
    assert "jiont" in _problems(cfg, repo_root)


# -- YAML: duplicate keys and syntax errors name the file and the line (issue #13) ----------------
DUPLICATE = """seed: 1
hands:
  build: [inspire]
  on_invalid: stop
  build: [shadow]
"""


def test_load_yaml_rejects_a_duplicate_key_with_file_and_line(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text(DUPLICATE)
    with pytest.raises(ConfigError) as e:
        load_yaml(p)
    assert str(e.value) == f"{p}:5:3: duplicate key 'build' (first at line 3)"
    with pytest.raises(ConfigError, match=r"dup\.yaml:5:3: duplicate key 'build'"):
        load_config(p)


def test_duplicate_keys_at_the_top_and_merge_keys(tmp_path):
    p = tmp_path / "top.yaml"
    p.write_text("seed: 1\nworkdir: a\nseed: 2\n")
    with pytest.raises(ConfigError, match=r"top\.yaml:3:1: duplicate key 'seed' \(first at line 1\)"):
        load_yaml(p)
    p.write_text("base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  x: 3\n")  # a merge key may be overridden
    assert load_yaml(p)["other"] == {"x": 3, "y": 2}


def test_config_check_cli_names_the_duplicate(tmp_path, capsys):
    from dexdata import cli

    p = tmp_path / "dup.yaml"
    p.write_text(DUPLICATE)
    assert cli.main(["config", "check", str(p)]) == 1
    assert f"{p}:5:3: duplicate key 'build'" in capsys.readouterr().err


def test_yaml_syntax_error_names_file_and_line(tmp_path, capsys):
    from dexdata import cli

    p = tmp_path / "bad.yaml"
    p.write_text("seed: 1\nobjects: [unclosed\nhands: {}\n")
    with pytest.raises(ConfigError) as e:
        load_yaml(p)
    assert str(e.value).startswith(f"{p}:3:6: not valid YAML: ")
    assert cli.main(["config", "check", str(p)]) == 1
    assert f"{p}:3:6: not valid YAML" in capsys.readouterr().err


def test_check_config_files_lists_every_bad_file(tmp_path, repo_root):
    from dexdata.config import check_config_files

    dup, bad = tmp_path / "dup.yaml", tmp_path / "bad.yaml"
    dup.write_text(DUPLICATE)
    bad.write_text("a: [\n")
    check_config_files([repo_root / "config" / "config.yaml", repo_root / "config" / "ci.yaml"])
    with pytest.raises(ConfigError) as e:
        check_config_files([DEFAULT_CONFIG_PATH, dup, bad])
    assert "2 problem(s)" in str(e.value) and f"{dup}:5:3" in str(e.value) and f"{bad}:2:1" in str(e.value)


def test_the_shipped_configs_publish_and_work_apart(repo_root):
    """config.yaml, ci.yaml, gpu.yaml and the SLURM smoke overlay (ci.yaml + slurm-smoke.yaml), run
    one after another in one checkout, write to their own work folders and publish their own
    releases (<root>/<name>/<version>): a CI run after a default run does not meet the default's
    published version (issue #16: both were dexdata-default 0.1.0), and the default keeps its name."""
    overlays = {"config.yaml": [], "ci.yaml": ["ci.yaml"], "gpu.yaml": ["gpu.yaml"],
                "slurm-smoke.yaml": ["ci.yaml", "slurm-smoke.yaml"]}
    configs = {name: load_config(*[repo_root / "config" / f for f in files]) for name, files in overlays.items()}
    assert configs["config.yaml"]["release"]["name"] == "dexdata-default"
    releases = {n: (c["release"]["root"], c["release"]["name"], c["release"]["version"]) for n, c in configs.items()}
    assert len(set(releases.values())) == 4, releases
    assert len({c["release"]["name"] for c in configs.values()}) == 4, releases
    assert len({c["workdir"] for c in configs.values()}) == 4


def test_the_resolved_config_file_round_trips_and_bad_files_are_named(tmp_path):
    cfg = {"b": {"y": [1, 2.5, None], "x": "s"}, "a": True}
    path = write_resolved_config(cfg, tmp_path / "sub" / "config.json")
    got = read_resolved_config(path)
    assert got == cfg and list(got) == ["a", "b"] and list(got["b"]) == ["x", "y"]
    with pytest.raises(ConfigError, match="missing.json: resolved config file not found"):
        read_resolved_config(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json: not a JSON resolved config"):
        read_resolved_config(tmp_path / "bad.json")
    (tmp_path / "list.json").write_text("[1]")
    with pytest.raises(ConfigError, match="list.json: the resolved config must be a mapping, not list"):
        read_resolved_config(tmp_path / "list.json")


def test_the_libyaml_reader_gives_pyyamls_content_and_messages(repo_root, tmp_path):
    """read_yaml parses with libyaml's parser (the Snakemake start reads the schema and the configs
    with it): every shipped YAML file reads as PyYAML's own parser reads it, and a file libyaml
    rejects is named with PyYAML's message, not libyaml's wording."""
    from dexdata.config import UniqueKeyLoader, read_yaml

    files = sorted((repo_root / "config").rglob("*.yaml"))
    assert len(files) >= 5
    for path in files:
        assert read_yaml(path) == yaml.load(path.read_text(), Loader=UniqueKeyLoader), path  # noqa: S506
    p = tmp_path / "bad.yaml"
    p.write_text("seed: 1\nbroken: a: b\n")
    with pytest.raises(ConfigError) as e:
        read_yaml(p)
    assert str(e.value) == f"{p}:2:10: not valid YAML: mapping values are not allowed here"
