"""The package layering of src/dexdata, read from the import statements (ast, no import executed).

- every package (and top-level module) sits in a layer and imports only from its own or lower
  layers, so there is no cycle between packages;
- dexdata's own imports are at the top of files (a function-local import is only for an optional
  heavy third-party dependency, never for a dexdata module), except in the entry points of
  LAZY_ENTRY_POINTS: a stage's ``__main__`` holds its command declaration (``COMMANDS``), which the
  Snakefile reads when it loads (rules/common.smk's ``cli()``), so it imports the stage's code (torch,
  warp, the physics engine) only when the command runs; ``dexdata/__init__`` keeps ``import dexdata``
  light;
- only ``dexdata.physics.<engine>`` imports a physics engine;
- no source file is longer than 700 lines.
The layers are docs/architecture.md's; a new package gets a line here.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[3] / "src" / "dexdata"

# lowest first; a unit imports only from units of its own or a lower layer
LAYERS = [
    {"errors", "seeding", "transforms", "machine", "paths", "params", "cli_util", "kernels_setup", "devices", "lazy"},
    {"io", "tables", "urdf", "resources"},
    {"kernels", "objects"},
    {"hands"},
    {"physics"},
    {"assets", "config"},
    {"grasp"},
    {"metrics", "motion"},
    {"seed", "sim", "model", "debias"},
    {"generate", "evaluate"},
    {"release"},
    {"export", "view", "cli", "__init__"},
    {"envs"},
    {"policy"},
]
# engine -> the backend packages that may import it (MuJoCo Warp steps the mujoco package's MjModel)
ENGINES = {"sapien": ("physics.sapien",), "mujoco": ("physics.mujoco", "physics.mjwarp"),
           "mujoco_warp": ("physics.mjwarp",)}
MAX_LINES = 700
LAZY_ENTRY_POINTS = ("__main__.py", "dexdata/__init__.py", "dexdata/cli.py")


def _unit(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _module(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(["dexdata", *parts])


def _imports(tree: ast.Module):
    """(node, imported module, at top level) for every import; top level includes `if` blocks and
    `try` blocks at module level (optional imports)."""
    top = set()
    for node in tree.body:
        for sub in ast.walk(node) if isinstance(node, (ast.If, ast.Try)) else [node]:
            top.add(id(sub))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name, id(node) in top
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node, node.module, id(node) in top
            if node.module == "dexdata":
                for a in node.names:
                    yield node, f"dexdata.{a.name}", id(node) in top


FILES = sorted(p for p in SRC.rglob("*.py"))
LAYER_OF = {u: i for i, layer in enumerate(LAYERS) for u in layer}


def test_every_unit_has_a_layer():
    units = {_unit(p) for p in FILES}
    assert not units - set(LAYER_OF), f"packages without a layer in {__file__}: {sorted(units - set(LAYER_OF))}"


def test_packages_import_only_their_own_or_lower_layers():
    bad = []
    for path in FILES:
        me = _unit(path)
        for node, mod, _ in _imports(ast.parse(path.read_text())):
            parts = mod.split(".")
            if parts[0] != "dexdata" or len(parts) < 2:
                continue
            other = parts[1]
            if other != me and LAYER_OF.get(other, -1) > LAYER_OF.get(me, -1):
                bad.append(f"{path.relative_to(SRC)}:{node.lineno}: {me} (layer {LAYER_OF.get(me)}) imports "
                           f"{mod} (layer {LAYER_OF.get(other)})")
    assert not bad, "\n".join(bad)


def test_no_cycle_between_packages():
    edges = defaultdict(set)
    for path in FILES:
        me = _unit(path)
        for _, mod, _ in _imports(ast.parse(path.read_text())):
            parts = mod.split(".")
            if parts[0] == "dexdata" and len(parts) > 1 and parts[1] != me:
                edges[me].add(parts[1])
    seen, stack, cycles = set(), [], []

    def visit(u):
        if u in stack:
            cycles.append(stack[stack.index(u):] + [u])
            return
        if u in seen:
            return
        seen.add(u)
        stack.append(u)
        for v in sorted(edges[u]):
            visit(v)
        stack.pop()

    for u in sorted(edges):
        visit(u)
    assert not cycles, [" -> ".join(c) for c in cycles]


def test_dexdata_imports_are_at_the_top_of_files():
    local = []
    for path in FILES:
        if str(path).endswith(LAZY_ENTRY_POINTS):
            continue
        for node, mod, top in _imports(ast.parse(path.read_text())):
            if mod.split(".")[0] == "dexdata" and not top:
                local.append(f"{path.relative_to(SRC)}:{node.lineno}: {mod}")
    assert not local, "function-local dexdata imports:\n" + "\n".join(local)


def test_only_the_physics_backends_import_an_engine():
    bad = []
    for path in FILES:
        module = _module(path)
        for node, mod, _ in _imports(ast.parse(path.read_text())):
            engine = mod.split(".")[0]
            if engine in ENGINES and not any(module.startswith(f"dexdata.{p}") for p in ENGINES[engine]):
                bad.append(f"{path.relative_to(SRC)}:{node.lineno}: imports {mod}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_source_files_stay_short(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(SRC)} has {n} lines (> {MAX_LINES}): split it by concern"
