"""The one-declaration CLI: argparse built from COMMANDS, values parsed as the JSON arguments were."""

import json
from pathlib import Path

import pytest

from dexdata.cli_util import Command, Opt, build_parser, config_value, flag


def test_config_values_arrive_as_their_json_round_trip():
    value = {"b": [1, 2.0, None, True], "a": {"z": 1e-05, "y": "it's (x)"}, "c": (3, 4)}
    want = json.loads(json.dumps(value, sort_keys=True))
    for text in (str(value), json.dumps(value)):
        got = config_value(text)
        assert got == want and repr(got) == repr(want)  # types and key order too
    assert config_value("None") is None and config_value("1") == 1 and isinstance(config_value("1.0"), float)


def test_parser_from_the_declaration():
    commands = {"run": Command("x", {
        "hand_dir": Opt("path"), "scales": Opt("numbers"), "spec": Opt("value"), "joint": Opt("str", default=None),
        "only": Opt("bool", default=False), "dirs": Opt("paths", default=[]), "out": Opt("path", rule=True)})}
    assert commands["run"].param_options() == ["hand_dir", "scales", "spec", "joint", "only", "dirs"]
    assert commands["run"].rule_options() == ["out"] and flag("hand_dir") == "--hand-dir"
    args = build_parser("p", commands).parse_args(
        ["run", "--hand-dir", "h", "--scales", "0.08", "1", "--spec", "{'k': 1}", "--joint", "None", "--only",
         "True", "--dirs", "--out", "o"])
    assert args.hand_dir == Path("h") and args.scales == [0.08, 1] and isinstance(args.scales[1], int)
    assert args.spec == {"k": 1} and args.joint is None and args.only is True and args.dirs == []
    with pytest.raises(SystemExit):
        build_parser("p", commands).parse_args(["run", "--scales", "1", "--spec", "{}", "--out", "o"])
    with pytest.raises(ValueError):
        Opt("dict")


def test_job_error_reason_reads_the_jobs_log(tmp_path):
    """What the Snakefile's onerror handler prints for a failed job (issue #13)."""
    from types import SimpleNamespace

    from dexdata.cli_util import failed_job_reasons, job_error_reason

    dexdata_error = tmp_path / "a.log"
    dexdata_error.write_text("2026 INFO dexdata: start\nerror: /x/hand.urdf: description: joint 'j1': bad\n\n")
    traceback = tmp_path / "b.log"
    traceback.write_text("Traceback (most recent call last):\n  File \"x\", line 1\nKeyError: 'hand'\n")
    assert job_error_reason(dexdata_error) == "error: /x/hand.urdf: description: joint 'j1': bad"
    assert job_error_reason(traceback) == "KeyError: 'hand'"
    assert job_error_reason(tmp_path / "none.log") is None
    jobs = [SimpleNamespace(rule=SimpleNamespace(name="hand_model"), wildcards_dict={"hand": "toy"},
                            log=[str(dexdata_error)]),
            SimpleNamespace(rule=SimpleNamespace(name="index_hands"), wildcards_dict={}, log=[str(tmp_path / "n")])]
    assert failed_job_reasons(jobs) == [
        "hand_model (hand=toy): error: /x/hand.urdf: description: joint 'j1': bad",
        f"index_hands: no reason in its log {tmp_path / 'n'}",
    ]
