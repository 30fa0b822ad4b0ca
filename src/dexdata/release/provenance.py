"""Provenance of a release (``meta/manifest.json``), derived from what ran rather than listed by hand.

- :func:`versions`: python, and every installed distribution the engine can import: those that
  provide a module the package's source imports (read with ``ast``, so function-local and optional
  imports count), the ``package://`` packages of the hand descriptions, and the requirements
  closure of the ``dexdata`` distribution (each requirement's own requirements, extras left out).
  A module imported by the source that no installed distribution provides is recorded as
  ``null`` under its module name.
- :func:`code_hashes`: one sha256 per top-level unit of the package tree (every file below
  ``src/dexdata/<unit>/``, key ``<unit>``, or the module ``src/dexdata/<unit>.py``, key
  ``<unit>.py``), plus the workflow files:
  ``Snakefile``, each ``rules/*.smk``, ``config/schema.yaml``, ``pyproject.toml``.
- :func:`source_hashes`: the original inputs: each built hand's description file and every file
  it references (meshes, includes), each object's source files (procedural objects: their
  generator and seed, no file).
- :func:`git_info` (commit, dirty, the remote's URL without credentials), :func:`platform_info`
  (CPU model, the BLAS numpy uses, threadpoolctl's view when installed).
- :func:`compute_devices`: what the device jobs of the release's stages ran on, from the lines
  ``dexdata.devices`` wrote into their logs (CPU, or the CUDA card, its memory, driver and CUDA
  versions), one entry per distinct (stage, rule, device description) with its job count.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import platform
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable
from xml.etree import ElementTree

import numpy as np
from packaging.markers import UndefinedEnvironmentName
from packaging.requirements import InvalidRequirement, Requirement

from dexdata.devices import read_compute
from dexdata.errors import DexdataError
from dexdata.hands.registry import resolve_description
from dexdata.objects.sources import enumerate_objects
from dexdata.release.checksums import sha256_file
from dexdata.urdf import resolve_mesh_path

DIST = "dexdata"
# the stages whose jobs make a release's demonstrations (their logs: logs/<stage>/<rule>/<key>.log)
RELEASE_STAGES = ("seed", "trajectories", "simulate", "articulation", "generate")
WORKFLOW_FILES = ("Snakefile", "config/schema.yaml", "pyproject.toml")
WORKFLOW_GLOBS = ("rules/*.smk",)


def imported_modules(src: Path) -> set[str]:
    """Top-level names of the modules the package's source imports, standard library and the
    package itself left out."""
    out: set[str] = set()
    for f in sorted(src.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out - set(sys.stdlib_module_names) - {src.name, "__future__"}


def _canonical(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


def _installed() -> dict[str, tuple[str, list[str]]]:
    """``canonical name -> (version, requirements)`` of every installed distribution (one scan; the
    first on sys.path wins, as for imports)."""
    out: dict[str, tuple[str, list[str]]] = {}
    for d in metadata.distributions():
        name = d.metadata["Name"]
        if name and _canonical(name) not in out:
            out[_canonical(name)] = (d.version, list(d.requires or []))
    return out


def _requirements_closure(root: str, installed: dict[str, tuple[str, list[str]]]) -> set[str]:
    seen: set[str] = set()
    todo = [_canonical(root)]
    while todo:
        for text in installed.get(todo.pop(), ("", []))[1]:
            try:
                req = Requirement(text)
                if req.marker is not None and not req.marker.evaluate({"extra": ""}):
                    continue
            except (InvalidRequirement, UndefinedEnvironmentName):
                continue
            key = _canonical(req.name)
            if key not in seen:
                seen.add(key)
                todo.append(key)
    return seen


def versions(src: Path, extra_modules: Iterable[str] = ()) -> dict[str, str | None]:
    """``python`` and ``distribution -> version`` (module doc); sorted by name."""
    installed = _installed()
    providers = metadata.packages_distributions()
    dists: set[str] = {_canonical(DIST)} | _requirements_closure(DIST, installed)
    for module in imported_modules(src) | set(extra_modules):
        dists |= {_canonical(d) for d in providers.get(module, [])} or {_canonical(module)}
    return {"python": sys.version.split()[0],
            **{d: installed[d][0] if d in installed else None for d in sorted(dists)}}


def _tree_digest(root: Path, files: list[Path]) -> str:
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


# bytecode, and the viewer's npm folders (src/dexdata/view/web: installed and built by environments/viewer.sh)
BUILD_DIRS = {"__pycache__", "node_modules", "dist"}


def code_hashes(src: Path, repo: Path | None) -> dict[str, str]:
    """``unit -> sha256`` of the package tree ``src`` (keys: the subpackage or module name, e.g.
    ``metrics``, ``seeding.py``; every file but bytecode and the viewer's build folders, which
    ``package-lock.json`` pins: ``BUILD_DIRS``) and of the workflow files of the checkout ``repo``
    (keys: their paths, e.g. ``rules/release.smk``)."""
    out = {}
    files = sorted(p for p in src.rglob("*") if p.is_file() and not BUILD_DIRS & set(p.parts)
                   and p.suffix not in (".pyc", ".pyo"))
    units: dict[str, list[Path]] = {}
    for f in files:
        rel = f.relative_to(src)
        units.setdefault(rel.parts[0] if len(rel.parts) > 1 else rel.name, []).append(f)
    for unit, fs in sorted(units.items()):
        out[unit] = _tree_digest(src.parent, fs)
    if repo is not None:
        wf = [repo / p for p in WORKFLOW_FILES] + [p for g in WORKFLOW_GLOBS for p in sorted(repo.glob(g))]
        for f in wf:
            if f.is_file():
                out[f.relative_to(repo).as_posix()] = sha256_file(f)
    return out


def _mjcf_files(path: Path, meshdir: Path | None = None, seen: set[Path] | None = None) -> set[Path]:
    seen = set() if seen is None else seen
    if path in seen:
        return set()
    seen.add(path)
    root = ElementTree.parse(path).getroot()
    out = {path}
    compiler = root.find("compiler")
    base = path.parent
    if compiler is not None:
        meshdir = base / (compiler.get("meshdir") or compiler.get("assetdir") or "") if meshdir is None else meshdir
    meshdir = meshdir or base
    for elem in root.iter():
        file = elem.get("file")
        if file is None:
            continue
        if elem.tag == "include":
            out |= _mjcf_files(base / file, meshdir, seen)
        elif (meshdir / file).is_file():
            out.add(meshdir / file)
        elif (base / file).is_file():
            out.add(base / file)
    return out


def description_files(description: Path) -> set[Path]:
    """A hand description file and the files it references (URDF ``filename``, MJCF ``file``)."""
    if description.suffix.lower() == ".xml":
        return _mjcf_files(description)
    out = {description}
    for elem in ElementTree.parse(description).getroot().iter():
        name = elem.get("filename")
        if name:
            try:
                out.add(resolve_mesh_path(description, name))
            except DexdataError:
                continue
    return out


def _common_root(paths: set[Path]) -> Path:
    return Path(os.path.commonpath([str(p) for p in paths])) if len(paths) > 1 else next(iter(paths)).parent


def source_hashes(config: dict[str, Any], repo: Path) -> dict[str, Any]:
    """The original inputs (module doc): ``{"hands": {hand: {"description", "files": {rel: sha256}}},
    "objects": {object_id: {"source", "files": {path: sha256}}}}``. A hand description or an object
    source that cannot be read now (a hand skipped by ``hands.on_invalid: skip``, a moved folder) is
    recorded with its ``error`` instead of failing the release."""
    hands: dict[str, Any] = {}
    registry = config.get("hands", {}).get("registry", {})
    for h in config.get("hands", {}).get("build", []):
        uri = registry.get(h, {}).get("description")
        if uri is None:
            continue
        try:
            files = description_files(resolve_description(uri, repo))
        except (DexdataError, OSError, ElementTree.ParseError) as exc:
            hands[h] = {"description": uri, "files": {}, "error": str(exc)}
            continue
        root = _common_root(files)
        hands[h] = {"description": uri, "files": {p.relative_to(root).as_posix(): sha256_file(p)
                                                  for p in sorted(files)}}
    objects: dict[str, Any] = {}
    if "objects" in config:
        try:
            specs = enumerate_objects(config["objects"], int(config.get("seed", 0)), repo)
        except (DexdataError, OSError) as exc:
            return {"hands": hands, "objects": {}, "objects_error": str(exc)}
        for spec in specs:
            files = [*spec.files, *spec.extra.get("companion_files", [])]
            objects[spec.object_id] = {"source": spec.source, "files": {str(f): sha256_file(f) for f in files}}
    return {"hands": hands, "objects": objects}


def description_packages(config: dict[str, Any]) -> set[str]:
    """The python packages named by the hand descriptions' ``package://`` URIs."""
    registry = config.get("hands", {}).get("registry", {})
    return {str(registry[h]["description"])[len("package://"):].split("/")[0]
            for h in config.get("hands", {}).get("build", [])
            if str(registry.get(h, {}).get("description", "")).startswith("package://")}


def _run(repo: Path, *args: str) -> str | None:
    try:
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                              check=True).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


def repository_url(repo: Path) -> str | None:
    """The checkout's remote (``origin``, else the first one), credentials removed."""
    remote = _run(repo, "config", "--get", "remote.origin.url")
    if remote is None:
        names = (_run(repo, "remote") or "").split()
        remote = _run(repo, "config", "--get", f"remote.{names[0]}.url") if names else None
    return re.sub(r"^(\w+://)[^/@]*@", r"\1", remote) if remote else None


def git_info(repo: Path) -> dict[str, Any]:
    commit = _run(repo, "rev-parse", "HEAD")
    status = _run(repo, "status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "dirty": None if commit is None else bool(status), "url": repository_url(repo)}


def cpu_model() -> str | None:
    """The CPU's model name (/proc/cpuinfo on Linux, sysctl on macOS, else platform.processor())."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    if sys.platform == "darwin":
        try:
            return subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True,
                                  check=True).stdout.strip() or None
        except (OSError, subprocess.CalledProcessError):
            pass
    return platform.processor() or None


def blas_info() -> dict[str, Any]:
    """The BLAS numpy was built with (``numpy.show_config``) and, with threadpoolctl installed, the
    BLAS/OpenMP libraries loaded now (API, version, threads)."""
    out: dict[str, Any] = {}
    try:
        deps = np.show_config(mode="dicts").get("Build Dependencies", {})
        out["numpy"] = {f"{k}_{f}": deps[k][f] for k in ("blas", "lapack") for f in ("name", "version")
                        if deps.get(k, {}).get(f) is not None}
    except (TypeError, AttributeError):  # numpy < 1.26 has no mode="dicts"
        out["numpy"] = None
    try:
        import threadpoolctl  # optional: not a dependency
    except ImportError:
        out["threadpools"] = None
    else:
        out["threadpools"] = [{k: lib.get(k) for k in ("user_api", "internal_api", "version", "num_threads")}
                              for lib in threadpoolctl.threadpool_info()]
    return out


def platform_info() -> dict[str, Any]:
    return {"system": platform.platform(), "machine": platform.machine(), "processor": platform.processor(),
            "cpu_model": cpu_model(), "cpus": os.cpu_count(), "blas": blas_info()}


def compute_devices(workdir: Path, stages: Iterable[str] = RELEASE_STAGES) -> list[dict[str, Any]]:
    """The manifest's ``compute``: ``[{"stage", "rule", "jobs", "device", "kind", ...}]``, one entry per
    distinct (stage, rule, :func:`dexdata.devices.describe_device` entry) over the job logs
    ``<workdir>/logs/<stage>/<rule>/**/*.log`` of ``stages``; ``jobs``: how many logs hold it. Sorted
    by stage, rule, device. A job that leased no device (a CPU-only step) has no entry. The logs are
    those in the work folder now: a job of an earlier config whose log is still there counts too."""
    found: dict[tuple[str, str, str], int] = {}
    for stage in stages:
        root = Path(workdir) / "logs" / stage
        for log in sorted(root.rglob("*.log")) if root.is_dir() else []:
            rule = log.relative_to(root).parts[0]
            for entry in {json.dumps(e, sort_keys=True) for e in read_compute(log)}:
                found[(stage, rule, entry)] = found.get((stage, rule, entry), 0) + 1
    out = [{"stage": stage, "rule": rule, "jobs": n, **json.loads(entry)}
           for (stage, rule, entry), n in found.items()]
    return sorted(out, key=lambda e: (e["stage"], e["rule"], e["device"], json.dumps(e, sort_keys=True)))
