"""Load and validate a dexdata configuration.

Validation runs in two passes, and every problem found is reported in one error
(collect, then raise once):

1. the JSON Schema in ``config/schema.yaml`` (unknown keys, wrong types, ranges), with each
   message naming the key path, e.g. ``objects.coacd.threshold``;
2. semantic checks the schema cannot express: paths that must exist, hand names in
   ``hands.build`` that are not in the registry, procedural family names, duplicate source names;
3. the hands of ``hands.build``, read as the ``hand_model`` job reads them and checked for physics
   (:mod:`dexdata.hands.validate`): with ``hands.on_invalid: stop`` (the default) an invalid hand is
   a problem; with ``skip`` it is left out of the run (:func:`hand_rejects`, the Snakefile's ``HANDS``)
   and recorded in ``assets/hand_rejects.parquet``.

YAML files are read with :class:`UniqueKeyLoader`: a key given twice in one mapping is an error, and
syntax errors and duplicate keys name the file and the line. The Snakefile calls
:func:`check_config_files` on the files Snakemake loaded and :func:`check_config` before any job is
scheduled.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import yaml

from dexdata import paths
from dexdata.errors import ConfigError
from dexdata.hands.registry import resolve_description
from dexdata.hands.validate import check_hands
from dexdata.objects.procedural import FAMILIES
from dexdata.objects.sources import source_problems
from dexdata.params import REPO_ROOT, resolve_path  # noqa: F401 (re-exported for the CLIs)

SCHEMA_PATH = REPO_ROOT / "config" / "schema.yaml"
# backends whose articulation_rollouts are not built: the one list the check before any job reads
# (articulation_engine_problems, for simulate.backend and simulate.require); name -> why
ARTICULATION_UNBUILT: dict[str, str] = {}  # every backend builds the task now (mjwarp since issue #14)
DEFAULT_CONFIG_PATH = REPO_ROOT / "config" / "config.yaml"


class _UniqueKeys:
    """The duplicate-key check of the loaders below (a constructor method: Python with either
    parser)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue  # SafeLoader reports an unhashable key itself
                line = key_node.start_mark.line + 1
                if key in first:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first at line {first[key]})", key_node.start_mark)
                first[key] = line
        return super().construct_mapping(node, deep=deep)


class UniqueKeyLoader(_UniqueKeys, yaml.SafeLoader):
    """PyYAML's SafeLoader, but a mapping that repeats a key is an error (SafeLoader keeps the last
    value). Merge keys (``<<: *anchor``) may still be overridden, as YAML intends."""


# the same loader on libyaml's parser, where PyYAML has it: the schema and the default config parse
# in ~0.1 s instead of ~0.8 s, and every Snakemake start reads them (docs/decisions.md "YAML through
# libyaml"); read_yaml reads a file it rejects again with UniqueKeyLoader, for PyYAML's messages
class _FastUniqueKeyLoader(_UniqueKeys, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """UniqueKeyLoader on libyaml's parser (PyYAML's own without libyaml)."""


def yaml_error_message(path: str | Path, error: yaml.YAMLError) -> str:
    """``<file>:<line>:<column>: <problem>`` of a YAML error (syntax or duplicate key)."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error)
    context = getattr(error, "context", None)
    if context and "duplicate key" not in problem:
        problem = f"{problem} ({context})"
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
    kind = "" if "duplicate key" in problem else "not valid YAML: "
    return f"{where}: {kind}{problem}"


def read_yaml(path: str | Path) -> Any:
    """A YAML file's content, with :class:`UniqueKeyLoader`; ConfigError naming the file and line of
    a syntax error or a duplicate key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    text = path.read_text()
    try:
        return yaml.load(text, Loader=_FastUniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError:
        pass  # PyYAML's own parser decides, with its messages (libyaml words them otherwise)
    try:
        return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as e:
        raise ConfigError(yaml_error_message(path, e)) from None


def load_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML mapping (a config file, the schema): :func:`read_yaml`, then a mapping at the top."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


def check_config_files(paths: list[str | Path]) -> None:
    """Read every config file Snakemake loaded (``configfile:``, ``--configfile``) again with
    :func:`load_yaml`: Snakemake's own loader keeps the last of two equal keys, and does not say
    where a syntax error is. Raises ConfigError naming the file and line of each problem."""
    messages = []
    for path in paths:
        try:
            load_yaml(path)
        except ConfigError as e:
            messages.append(str(e))
    if messages:
        body = "\n".join(f"  - {m}" for m in messages)
        raise ConfigError(f"invalid config file(s) ({len(messages)} problem(s)):\n{body}")


def load_schema(path: str | Path = SCHEMA_PATH) -> dict[str, Any]:
    return load_yaml(path)


def _key_path(error) -> str:
    parts = [str(p) for p in error.absolute_path]
    return ".".join(parts) if parts else "<top level>"


def _schema_messages(cfg: dict[str, Any], schema: dict[str, Any]) -> list[str]:
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema)
    messages: list[str] = []
    for err in sorted(validator.iter_errors(cfg), key=lambda e: list(map(str, e.absolute_path))):
        if err.validator == "oneOf" and isinstance(err.instance, dict) and "type" in err.instance:
            # A source entry: report the errors of the branch whose `type` matches.
            kind = err.instance["type"]
            types = [_branch_type(b) for b in err.validator_value]
            if kind not in types:
                messages.append(f"{_key_path(err)}.type: unknown source type {kind!r} (valid: {types})")
                continue
            index = types.index(kind)
            for sub in err.context:
                if sub.schema_path and sub.schema_path[0] == index:
                    path = ".".join([_key_path(err)] + [str(p) for p in sub.relative_path])
                    messages.append(f"{path}: {sub.message}")
            continue
        messages.append(f"{_key_path(err)}: {err.message}")
    return messages


def _branch_type(branch: dict[str, Any]) -> str | None:
    return branch.get("properties", {}).get("type", {}).get("const")


def _budget_messages(cfg: dict[str, Any], resolved: dict[str, Any]) -> list[str]:
    """The articulation proposal budget: a floor set in ``cfg`` must not exceed the cap
    (``resolved``: with the schema's defaults). A config that lowers only the cap is fine: the cap
    wins over the default floor (dexdata.generate.articulation.num_proposals)."""
    low = ((cfg.get("generate") or {}).get("articulation") or {}).get("min_proposals")
    high = resolved["generate"]["articulation"].get("max_proposals")
    if low is not None and high is not None and low > high:
        return [f"generate.articulation.min_proposals: {low} exceeds generate.articulation.max_proposals ({high})"]
    return []


def _semantic_messages(cfg: dict[str, Any], base_dir: Path) -> list[str]:
    messages: list[str] = []
    names: set[str] = set()
    for i, src in enumerate(cfg.get("objects", {}).get("sources", [])):
        key = f"objects.sources.{i}"
        name = src.get("name")
        if name in names:
            messages.append(f"{key}.name: duplicate source name {name!r}")
        names.add(name)
        if src.get("type") in ("mesh_dir", "dexgraspnet"):
            p = resolve_path(src["path"], base_dir)
            if not p.is_dir():
                messages.append(f"{key}.path: folder not found: {p}")
        if src.get("type") == "procedural" and isinstance(src.get("families"), list):
            for fam in src["families"]:
                if fam not in FAMILIES:
                    messages.append(
                        f"{key}.families: unknown family {fam!r} (valid: {', '.join(FAMILIES)})"
                    )
    # empty sources, object ids given twice (dexdata.objects.sources)
    messages += source_problems(cfg.get("objects") or {}, cfg.get("seed", 0), base_dir)
    arti = (cfg.get("articulation") or {}).get("objects") or {}
    for i, src in enumerate(arti.get("partnet") or []):
        if not isinstance(src, dict) or "path" not in src:
            continue  # the schema reports it
        p = resolve_path(src["path"], base_dir)
        if not (p / "mobility.urdf").is_file():
            messages.append(f"articulation.objects.partnet.{i}.path: no mobility.urdf in {p}")
    messages += articulation_engine_problems(cfg)
    scales = set(cfg.get("objects", {}).get("scales", []))
    for s in cfg.get("grasp", {}).get("scales", []):
        if s not in scales:
            messages.append(f"grasp.scales: {s} is not one of objects.scales {sorted(scales)}")
    hands = cfg.get("hands", {})
    registry = hands.get("registry", {}) or {}
    for name in hands.get("build", []):
        if name not in registry:
            messages.append(
                f"hands.build: hand {name!r} has no entry in hands.registry "
                f"(configured: {', '.join(sorted(registry)) or 'none'})"
            )

    for name, entry in registry.items():
        try:
            path = resolve_description(entry["description"], base_dir)
        except Exception as e:  # noqa: BLE001 - every failure becomes a message
            messages.append(f"hands.registry.{name}.description: {e}")
            continue
        if not Path(path).is_file():
            messages.append(f"hands.registry.{name}.description: file not found: {path}")
    return messages


def articulation_engine_problems(cfg: dict[str, Any]) -> list[str]:
    """A config with articulated objects cannot name an engine without the articulation task
    (:data:`ARTICULATION_UNBUILT`) in ``simulate.backend`` or ``simulate.require``: every engine
    labels every articulation trajectory. One message per key and engine."""
    sim = cfg.get("simulate") or {}
    arti = (cfg.get("articulation") or {}).get("objects") or {}
    n_art = int(arti.get("count", 0) or 0) + len(arti.get("partnet") or [])
    if not n_art:
        return []
    fix = (f"this config has {n_art} articulated object(s) (articulation.objects): set articulation.objects.count: "
           f"0 and no partnet entries, or")
    messages = []
    backend = sim.get("backend", "sapien")
    if backend in ARTICULATION_UNBUILT:
        messages.append(f"simulate.backend: {backend!r} {ARTICULATION_UNBUILT[backend]}; {fix} use backend 'sapien'")
    for name in dict.fromkeys(sim.get("require") or []):
        if name in ARTICULATION_UNBUILT:
            messages.append(f"simulate.require: {name!r} {ARTICULATION_UNBUILT[name]}; {fix} remove {name!r} from "
                            f"simulate.require")
    return messages


def apply_defaults(cfg: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """Fill in the schema's defaults (nested objects included); returns a new dict."""
    out = copy.deepcopy(cfg)
    _fill(out, schema, schema)
    return out


def _fill(node: Any, sub: dict[str, Any], root: dict[str, Any]) -> None:
    if "$ref" in sub:
        ref = sub["$ref"].split("/")[-1]
        sub = {**root["$defs"][ref], **{k: v for k, v in sub.items() if k != "$ref"}}
    if not isinstance(node, dict):
        return
    for key, prop in sub.get("properties", {}).items():
        if "$ref" in prop:
            ref = prop["$ref"].split("/")[-1]
            prop = {**root["$defs"][ref], **{k: v for k, v in prop.items() if k != "$ref"}}
        if key not in node and "default" in prop:
            node[key] = copy.deepcopy(prop["default"])
        if key in node:
            _fill(node[key], prop, root)
    extra = sub.get("additionalProperties")
    if isinstance(extra, dict):
        for key, value in node.items():
            if key not in sub.get("properties", {}):
                _fill(value, extra, root)


def check_config(
    cfg: dict[str, Any], base_dir: str | Path = REPO_ROOT, schema_path: str | Path = SCHEMA_PATH,
    source: str = "config",
) -> dict[str, Any]:
    """Validate ``cfg`` (schema + semantics); return it with defaults applied.

    Raises:
        ConfigError: listing every problem, each naming its key path or file.
    """
    schema = load_schema(schema_path)
    messages = _schema_messages(cfg, schema)
    if not messages:
        messages = _semantic_messages(cfg, Path(base_dir)) + _budget_messages(cfg, apply_defaults(cfg, schema))
    hint = ""
    if not messages and on_invalid(cfg) == "stop":
        messages = _hand_messages(cfg, Path(base_dir))
        if messages:
            hint = (f"\n(hands.on_invalid: stop; with skip, the other hands are built and the invalid ones "
                    f"recorded in {paths.HAND_REJECTS})")
    if messages:
        body = "\n".join(f"  - {m}" for m in messages)
        raise ConfigError(f"{source}: invalid configuration ({len(messages)} problem(s)):\n{body}{hint}")
    return apply_defaults(cfg, schema)


def on_invalid(cfg: dict[str, Any]) -> str:
    """``hands.on_invalid``: ``stop`` (the default) or ``skip``."""
    return (cfg.get("hands") or {}).get("on_invalid", "stop")


def _hand_messages(cfg: dict[str, Any], base_dir: Path) -> list[str]:
    return [f"hands.build: hand {name!r} cannot be built: {e}"
            for name, check in check_hands(cfg["hands"], base_dir).items() for e in check.errors]


def hand_rejects(cfg: dict[str, Any], base_dir: str | Path = REPO_ROOT) -> dict[str, dict[str, str]]:
    """The hands of ``hands.build`` that cannot be built: hand -> {description, reason} (the rows of
    ``assets/hand_rejects.parquet``); what ``hands.on_invalid: skip`` leaves out of the run. Raises
    ConfigError when no hand is left."""
    hands = cfg["hands"]
    rejects = {
        name: {"description": hands["registry"][name]["description"], "reason": "; ".join(check.errors)}
        for name, check in check_hands(hands, Path(base_dir)).items() if check.errors
    }
    if rejects and len(rejects) == len(hands["build"]):
        body = "\n".join(f"  - hands.build: hand {h!r} cannot be built: {r['reason']}" for h, r in rejects.items())
        raise ConfigError(f"hands.on_invalid: skip, but no hand of hands.build can be built:\n{body}")
    return rejects


def merge_configs(base: dict[str, Any], overlay: dict[str, Any]) -> dict[str, Any]:
    """``overlay`` merged over ``base``: mappings merge recursively, everything else replaces.

    This is how Snakemake combines ``--configfile`` overlays with the Snakefile's configfile.
    """
    out = copy.deepcopy(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_configs(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(
    *overlays: str | Path, base_dir: str | Path = REPO_ROOT, default: str | Path = DEFAULT_CONFIG_PATH,
) -> dict[str, Any]:
    """The default config with any overlay files merged over it, validated (:func:`check_config`).

    ``load_config()`` is the embedded default; ``load_config("config/ci.yaml")`` is what
    ``snakemake --configfile config/ci.yaml`` runs with.
    """
    cfg = load_yaml(default)
    names = [str(default)]
    for path in overlays:
        if Path(path).resolve() == Path(default).resolve():
            continue
        cfg = merge_configs(cfg, load_yaml(path))
        names.append(str(path))
    return check_config(cfg, base_dir=base_dir, source=" + ".join(names))


# -- the resolved config as a file --------------------------------------------------------------
# The release records the whole resolved config in its manifest. The workflow writes it to one file
# (rule release_config) and the release job reads it from there, so no shell line carries it.
def write_resolved_config(cfg: dict[str, Any], path: str | Path) -> Path:
    """Write ``cfg`` as JSON (sorted keys, one value per line) to ``path``; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(cfg, sort_keys=True, indent=1) + "\n", encoding="utf-8")
    return path


def read_resolved_config(path: str | Path) -> dict[str, Any]:
    """The config :func:`write_resolved_config` wrote, with sorted keys at every level (what the JSON
    round trip of the former ``--config '<json>'`` argument gave). A missing or malformed file, or
    one that is not a mapping, is a ConfigError naming the file."""
    path = Path(path)
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: resolved config file not found") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not a JSON resolved config: {e}") from e
    if not isinstance(value, dict):
        raise ConfigError(f"{path}: the resolved config must be a mapping, not {type(value).__name__}")
    return _sorted_keys(value)


def _sorted_keys(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _sorted_keys(value[k]) for k in sorted(value)}
    if isinstance(value, list):
        return [_sorted_keys(v) for v in value]
    return value
