"""The object folders the asset stage writes, as every later stage reads them (the contract between
the asset stage and its readers): per object ``prepared/`` (``mesh.obj``, the watertight mesh at unit
radius), ``coacd/`` (``part_NNN.obj`` convex parts), ``points/`` (``points.npy``), ``stable/``
(``stable_poses.parquet``), each with its status JSON (``ok`` / ``rejected`` / ``skipped``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from dexdata.io import read_json
from dexdata.paths import STATUS_JSON

MESH_FILE = "mesh.obj"
POINTS_FILE = "points.npy"
POSES_FILE = "stable_poses.parquet"


def read_status(step_dir: str | Path, step: str) -> dict[str, Any]:
    """The status JSON of one step folder (``step``: a key of :data:`dexdata.paths.STATUS_JSON`)."""
    return read_json(Path(step_dir) / STATUS_JSON[step])


def load_unit_mesh(prepared_dir: str | Path) -> trimesh.Trimesh:
    """The prepared (watertight, unit-radius) mesh of an object."""
    return trimesh.load(Path(prepared_dir) / MESH_FILE, force="mesh", process=False)


def load_convex_parts(coacd_dir: str | Path) -> list[np.ndarray]:
    """Vertices (unit radius, object frame) of each CoACD part, in part order."""
    files = sorted(Path(coacd_dir).glob("part_*.obj"))
    return [np.asarray(trimesh.load(f, force="mesh", process=False).vertices) for f in files]
