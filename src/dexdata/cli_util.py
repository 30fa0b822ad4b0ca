"""Small helpers shared by the ``python -m dexdata.<stage>`` entry points that rules call."""

from __future__ import annotations

import argparse
import ast
import json
import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from dexdata.errors import DexdataError


def json_arg(text: str) -> Any:
    """argparse type: a JSON value given on the command line."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not valid JSON: {e}") from e


def setup_logging(verbose: bool = True) -> logging.Logger:
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    return logging.getLogger("dexdata")


def run_main(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> None:
    """Run an entry point; a DexdataError becomes one clear line on stderr and exit code 1."""
    try:
        sys.exit(main(argv))
    except DexdataError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)


def job_error_reason(log_path: str | Path, tail_bytes: int = 65536) -> str | None:
    """The reason a job failed, from its log: the last ``error: ...`` line :func:`run_main` wrote (a
    DexdataError), else the last non-empty line (a traceback's exception); None without a log.

    The Snakefile's ``onerror`` handler prints it for every failed job, so Snakemake's output shows
    why a job failed and not only where its log is."""
    path = Path(log_path)
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - tail_bytes))
        lines = [ln.strip() for ln in f.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    if errors:
        return errors[-1]
    return lines[-1] if lines else None


def failed_job_reasons(jobs) -> list[str]:
    """``<rule> (<wildcards>): <reason>`` of Snakemake's failed jobs (group jobs unpacked), the
    reason from each job's log (:func:`job_error_reason`)."""
    out = []
    for group in jobs:
        for job in getattr(group, "jobs", None) or [group]:
            wildcards = ", ".join(f"{k}={v}" for k, v in dict(getattr(job, "wildcards_dict", {}) or {}).items())
            reasons = [r for r in (job_error_reason(log) for log in (job.log or [])) if r]
            where = f"{job.rule.name} ({wildcards})" if wildcards else job.rule.name
            out.append(f"{where}: {reasons[-1] if reasons else 'no reason in its log ' + ', '.join(map(str, job.log or []))}")
    return sorted(out)


# -- one declaration per command -------------------------------------------------------------------
# A stage's ``__main__`` declares each command once: option name -> Opt. argparse is built from it
# (build_parser), the rules' shell lines are generated from it (rules/common.smk: cli()), and
# tests/dag/test_cli.py checks every rule's params against it. An option comes from the rule's
# ``params`` (a config value, or a work-folder path as the job sees it) unless ``rule=True``: then the
# rule writes it from its input, output, wildcards or threads.
REQUIRED = object()

# kind -> (argparse type, nargs); the values reach the option as Snakemake formats a param:
# str(value), lists element by element
KINDS = ("path", "paths", "paths+", "int", "float", "str", "strs", "bool", "numbers", "value")


@dataclass(frozen=True)
class Opt:
    """One option of a command. ``kind``: path, paths (0 or more), paths+ (1 or more), int, float,
    str, strs, bool, numbers (a list of numbers, ints and floats kept apart), value (a structured
    config value: a mapping, a number or None)."""
    kind: str
    help: str = ""
    default: Any = REQUIRED
    rule: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown option kind {self.kind!r} (one of {KINDS})")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class Command:
    help: str
    options: dict[str, Opt] = field(default_factory=dict)

    def param_options(self) -> list[str]:
        """The options a rule passes as params, in declaration order."""
        return [name for name, o in self.options.items() if not o.rule]

    def rule_options(self) -> list[str]:
        return [name for name, o in self.options.items() if o.rule]


def flag(name: str) -> str:
    """The command-line flag of an option name: ``hand_dir`` -> ``--hand-dir``."""
    return "--" + name.replace("_", "-")


def _json_like(value: Any) -> Any:
    """``value`` as a JSON round trip gives it: mappings with sorted keys, sequences as lists."""
    if isinstance(value, dict):
        return {k: _json_like(value[k]) for k in sorted(value)}
    if isinstance(value, (list, tuple)):
        return [_json_like(v) for v in value]
    return value


class ConfigValue(dict):
    """A mapping of the config as a rule's param: on the shell line, JSON (what config_value parses);
    to Snakemake, and to its params rerun trigger, the dict it is."""
    def __str__(self) -> str:
        return json.dumps(self, sort_keys=True)


def config_values(value: Any) -> Any:
    """``value`` with every mapping in it a ConfigValue (lists stay lists)."""
    if isinstance(value, dict):
        return ConfigValue({k: config_values(v) for k, v in value.items()})
    if isinstance(value, list):
        return [config_values(v) for v in value]
    return value


class NotATrigger:
    """A param value that Snakemake's params rerun trigger does not see (it records values of builtin
    types only): for values that change no output, such as the warp kernel cache's location. On the
    shell line it is the value itself."""
    def __init__(self, value: Any):
        self.value = value

    def __str__(self) -> str:
        return str(self.value)

    def __repr__(self) -> str:
        return f"NotATrigger({self.value!r})"


def config_value(text: str) -> Any:
    """argparse type: a structured config value, as JSON or as Python writes it (a rule's param:
    ``str(dict)``). The same value the JSON round trip of the former string arguments gave."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError) as e:
            raise argparse.ArgumentTypeError(f"not a JSON or Python literal: {text[:80]!r}") from e
    return _json_like(value)


def number(text: str) -> int | float:
    value = config_value(text)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    return value


def boolean(text: str) -> bool:
    if text.lower() in ("true", "1", "yes"):
        return True
    if text.lower() in ("false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"not a boolean: {text!r}")


def _or_none(convert: Callable[[str], Any]) -> Callable[[str], Any]:
    """An optional option's type: the text ``None`` (a param that is None) is None."""
    def parse(text: str) -> Any:
        return None if text == "None" else convert(text)

    parse.__name__ = getattr(convert, "__name__", "value")
    return parse


_TYPES: dict[str, tuple[Callable[[str], Any], str | None]] = {
    "path": (Path, None), "paths": (Path, "*"), "paths+": (Path, "+"), "int": (int, None),
    "float": (float, None), "str": (str, None), "strs": (str, "*"), "bool": (boolean, None),
    "numbers": (number, "*"), "value": (config_value, None),
}


def add_options(p: argparse.ArgumentParser, options: dict[str, Opt]) -> None:
    for name, o in options.items():
        convert, nargs = _TYPES[o.kind]
        kwargs: dict[str, Any] = {"dest": name, "help": o.help or None}
        if nargs is not None:
            kwargs["nargs"] = nargs
        if o.required:
            kwargs["required"] = True
        else:
            kwargs["default"] = o.default
            if nargs is None and o.kind != "value":
                convert = _or_none(convert)
        kwargs["type"] = convert
        p.add_argument(flag(name), **kwargs)


def build_parser(prog: str, commands: dict[str, Command]) -> argparse.ArgumentParser:
    """argparse for ``python -m <prog> <command> ...``, one subparser per declared command."""
    p = argparse.ArgumentParser(prog=prog)
    sub = p.add_subparsers(dest="step", required=True)
    for name, command in commands.items():
        add_options(sub.add_parser(name, help=command.help), command.options)
    return p
