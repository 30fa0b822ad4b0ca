"""Shared fixtures: tiny real assets written to pytest's tmp folders."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture
def mesh_dir(tmp_path: Path) -> Path:
    """A mesh_dir source: two good objects (one file, one sub-folder) and broken files."""
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(d / "block.stl")
    sub = d / "can"
    sub.mkdir()
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(sub / "can.obj")
    (d / "empty.obj").write_text("")
    (d / "garbage.obj").write_text("this is not a mesh\nat all\n")
    v = np.array(trimesh.creation.box().vertices)
    v[0, 0] = np.nan
    faces = trimesh.creation.box().faces
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (d / "nan.obj").write_text("\n".join(lines) + "\n")
    return d
