"""Per-process caches of files every backend reads (no engine import).

A shard has many rows of one object and one hand: the hand's ``model.json`` and kinematics, and
an object's CoACD parts, are read once per process and file version (resolved path, modification
time, size), so that a rebuilt file is read again. A backend keeps its own engine-side caches
(e.g. :mod:`dexdata.physics.sapien.scene`'s parsed URDF builders) keyed by :func:`file_key`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from dexdata.hands.folders import MODEL_JSON, load_model_dir
from dexdata.hands.kinematics import HandKinematics
from dexdata.objects.folders import load_convex_parts

CACHE_SIZE = 32  # entries kept per cache and process (a hand is ~30 link builders, an object a few)
_hand_models: dict[tuple, tuple] = {}
_parts: dict[tuple, list] = {}


def file_key(path: Path) -> tuple:
    """A file's identity for the caches: resolved path, modification time and size."""
    st = path.stat()
    return str(path.resolve()), st.st_mtime_ns, st.st_size


def remember(cache: dict, key: tuple, value):
    """Store ``value`` under ``key``, dropping the oldest entry past :data:`CACHE_SIZE`."""
    if len(cache) >= CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def per_file_version(cache: dict, files: tuple, params: tuple, make):
    """``make()`` once per version of ``files`` (:func:`file_key`) and ``params``, kept in ``cache``;
    a missing file: ``make()`` itself, which raises naming it (a backend's per-hand simulators)."""
    try:
        key = (*(file_key(Path(f)) for f in files), *params)
    except FileNotFoundError:
        return make()
    hit = cache.get(key)
    return hit if hit is not None else remember(cache, key, make())


def convex_parts(coacd_dir: Path) -> list[np.ndarray]:
    """``dexdata.objects.folders.load_convex_parts`` of a folder, read once per version of its part files."""
    files = sorted(coacd_dir.glob("part_*.obj"))
    key = tuple(file_key(f) for f in files)
    parts = _parts.get(key) if files else None
    if parts is None:
        parts = load_convex_parts(coacd_dir)
        if files:
            remember(_parts, key, parts)
    return list(parts)


def hand_model(model_dir: Path, urdf: Path):
    """(spec, model, float64 kinematics) of a hand_model folder, loaded once per version of its
    ``model.json`` and of ``urdf`` (the simulation URDF the caller loads)."""
    key = (file_key(model_dir / MODEL_JSON), file_key(urdf))
    cached = _hand_models.get(key)
    if cached is None:
        spec, model, _ = load_model_dir(model_dir)
        cached = remember(_hand_models, key, (spec, model, HandKinematics(model, dtype=torch.float64)))
    return cached
