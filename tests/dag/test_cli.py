"""Rules call stages through one declaration per command (``COMMANDS`` in dexdata/<stage>/__main__.py):
every rule of the real workflow passes exactly its command's param options as named params, its shell
line names only declared options, and every param value reaches the stage as the JSON round trip of
the former string arguments gave it (same types, same key order)."""

from __future__ import annotations

import importlib
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, OutputSettings, ResourceSettings

from dexdata.cli_util import build_parser, flag

REPO = Path(__file__).resolve().parents[2]
CI = REPO / "config" / "ci.yaml"
RESOLVED_CONFIG_RULE = "release_config"
COMMAND = re.compile(r"python -m dexdata\.(\w+) ([\w-]+)")


@pytest.fixture(scope="module")
def workflow(tmp_path_factory):
    """The real workflow on the CI config (with the evaluation target), and its planned jobs."""
    tmp = tmp_path_factory.mktemp("cli")
    overlay = tmp / "o.yaml"
    overlay.write_text(yaml.safe_dump({"workdir": str(tmp / "work"), "kernel_cache": str(tmp / "cache")}))
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        wf = api.workflow(resource_settings=ResourceSettings(cores=2),
                          config_settings=ConfigSettings(configfiles=[CI, overlay]),
                          snakefile=REPO / "Snakefile", workdir=tmp)
        dag = wf.dag(DAGSettings(targets={"all", "evaluate"}))
        dag.execute_workflow(executor="dryrun")
        workflow = dag.workflow_api._workflow
        yield workflow, list(workflow.dag.jobs)


def _command(shellcmd: str):
    m = COMMAND.search(shellcmd or "")
    if m is None:
        return None
    return importlib.import_module(f"dexdata.{m.group(1)}.__main__").COMMANDS[m.group(2)]


def test_every_rule_passes_exactly_its_commands_param_options(workflow):
    wf, _ = workflow
    checked = 0
    for rule in wf.rules:
        names = list(rule.params.keys())
        command = _command(rule.shellcmd)
        if command is None:
            if rule.name == RESOLVED_CONFIG_RULE:  # writes the resolved config for the release job
                assert names == ["config"] and rule.shellcmd is None and rule.name in wf._localrules, rule.name
                continue
            assert names == [], f"{rule.name}: params {names} but no dexdata command"
            continue
        declared = command.param_options()
        missing, extra = sorted(set(declared) - set(names)), sorted(set(names) - set(declared))
        assert not missing and not extra, f"{rule.name}: params missing {missing}, not declared {extra}"
        flags = set(re.findall(r"(--[a-z0-9-]+) ", rule.shellcmd))
        assert flags <= {flag(n) for n in command.options}, f"{rule.name}: undeclared {flags}"
        required = {flag(n) for n, o in command.options.items() if o.required}
        assert required <= flags, f"{rule.name}: required options {sorted(required - flags)} not passed"
        assert "json" not in rule.shellcmd and "{config" not in rule.shellcmd
        if "kernel_cache" in names:  # a location: out of the params rerun trigger (test_generate.py)
            assert type(rule.params.kernel_cache).__name__ == "NotATrigger", rule.name
        checked += 1
    assert checked >= 25  # every stage rule of the workflow


def _json_round_trip(value):
    return json.loads(json.dumps(value, sort_keys=True))


def test_params_reach_the_stage_as_the_json_arguments_did(workflow):
    """Each planned job's shell line, parsed by its command's parser: every config value arrives equal
    to, of the same types as and with the key order of ``json.loads(json.dumps(v, sort_keys=True))``,
    what the former ``--x '<json>'`` arguments gave the stage."""
    wf, jobs = workflow
    seen = set()
    for job in jobs:
        command = _command(job.rule.shellcmd)
        if command is None:
            continue
        m = COMMAND.search(job.rule.shellcmd)
        stage = importlib.import_module(f"dexdata.{m.group(1)}.__main__")
        line = job.shellcmd.split(" > ")[0]
        argv = shlex.split(line)[4:]
        args = vars(build_parser("test", stage.COMMANDS).parse_args([m.group(2), *argv]))
        for name in command.param_options():
            value = job.params[name]
            got = args[name]
            kind = command.options[name].kind
            if type(value).__name__ == "NotATrigger":  # the kernel cache: its text, out of the rerun trigger
                assert str(got) == str(Path(str(value))) if kind == "path" else got == str(value), (name, got)
            elif kind in ("value", "numbers", "int", "float", "str", "strs", "bool"):
                want = _json_round_trip(value) if value is not None else None
                assert got == want and repr(got) == repr(want), (job.rule.name, name, got, want)
            elif kind in ("paths", "paths+"):
                assert [str(p) for p in got] == [str(Path(p)) for p in value], (job.rule.name, name)
            elif value is not None:
                assert str(got) == str(Path(str(value))), (job.rule.name, name)
            seen.add(job.rule.name)
    assert {"prepare_object", "seed_grasps", "simulate_lift", "propose", "release", "evaluate_synthesis"} <= seen


def test_no_shell_line_carries_the_whole_config(workflow):
    """Job shell lines name the config values their job reads; the release, which records the whole
    resolved config, reads it from the file rule release_config writes (issue #16: a 10 kB line)."""
    wf, jobs = workflow
    lines = {job.rule.name: job.shellcmd for job in jobs if _command(job.rule.shellcmd)}
    for rule, line in lines.items():
        assert '"workdir"' not in line and '"release":' not in line, rule  # top-level keys of the whole config
    release = lines["release"]
    assert re.search(r"--config \S+/release/dexdata-ci/0\.1\.0-config\.json ", release), release
    assert len(release) < 2000, len(release)


def test_a_snakemake_start_imports_no_torch_warp_or_engine(tmp_path):
    """What every job pays twice on SLURM (the sbatch script's and the job step's Snakemake parse the
    Snakefile, docs/scaling.md): a dry run of the CI config, read with ``python -X importtime``, imports
    neither torch nor warp nor a physics engine (the rules read command declarations, the config
    check and the physics registry, none of which needs them)."""
    overlay = tmp_path / "o.yaml"
    overlay.write_text(yaml.safe_dump({"workdir": str(tmp_path / "work"), "kernel_cache": str(tmp_path / "cache")}))
    res = subprocess.run([sys.executable, "-X", "importtime", "-m", "snakemake", "-n", "--snakefile",
                          str(REPO / "Snakefile"), "--directory", str(tmp_path), "--configfile", str(CI),
                          str(overlay)], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0 and "This was a dry-run" in res.stdout, (res.stdout + res.stderr)[-3000:]
    imported = set(re.findall(r"^import time:\s+\d+ \|\s+\d+ \|\s+(\S+)$", res.stderr, flags=re.M))
    assert len(imported) > 100  # the import table was read
    heavy = sorted(imported & {"torch", "warp", "sapien", "mujoco", "mujoco_warp", "coacd"})
    assert not heavy, heavy
