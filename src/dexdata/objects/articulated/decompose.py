"""Convex decomposition of articulated links (CoACD, or the convex hull when it fails).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from dexdata.objects.articulated.model import ArticulatedObject, convex_hull_mesh, plain_mesh
from dexdata.objects.articulated.reader import read_object
from dexdata.objects.articulated.writer import write_object
from dexdata.params import from_config
from dexdata.seeding import derive_seed


@dataclass(frozen=True)
class CoacdParams:
    """CoACD settings for per-link decomposition (small defaults: links are simple)."""

    threshold: float = 0.08
    max_convex_hull: int = 8
    preprocess_resolution: int = 30
    resolution: int = 1000
    mcts_iterations: int = 40
    mcts_nodes: int = 10
    mcts_max_depth: int = 2

    @classmethod
    def from_config(cls, cfg: dict) -> "CoacdParams":
        return from_config(cls, cfg)


def convex_decompose(mesh: trimesh.Trimesh, params: CoacdParams = CoacdParams(),
                     seed: int = 0) -> tuple[list[trimesh.Trimesh], str]:
    """CoACD convex parts of one link mesh (same frame), or its convex hull if CoACD fails.

    Returns:
        (parts, method) with method ``coacd`` or ``convex_hull``.
    """
    import coacd  # here: reading an object (dexdata.physics on a GPU box) needs no CoACD

    coacd.set_log_level("error")
    try:
        result = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32)),
            threshold=float(params.threshold), max_convex_hull=int(params.max_convex_hull),
            preprocess_resolution=int(params.preprocess_resolution), resolution=int(params.resolution),
            mcts_iterations=int(params.mcts_iterations), mcts_nodes=int(params.mcts_nodes),
            mcts_max_depth=int(params.mcts_max_depth), seed=int(seed) % (2**31 - 1),
        )
    except Exception:  # noqa: BLE001 - CoACD raises plain RuntimeErrors
        result = []
    parts = []
    for verts, faces in result:
        if len(verts) >= 4:
            hull = trimesh.convex.convex_hull(np.asarray(verts, np.float64))
            if hull.volume > 0.0:
                parts.append(plain_mesh(hull.vertices, hull.faces))
    if not parts:
        return [convex_hull_mesh(mesh.vertices, 1e-4)], "convex_hull"
    return parts, "coacd"


def decompose_all(obj: ArticulatedObject, decompose: str, params: CoacdParams, seed: int) -> dict[str, Any]:
    """Fill every link's convex parts in place; return the decomposition record."""
    for link in obj.links:
        if link.mesh is None:
            link.convex_parts, link.convex_method = [], "none"
        elif decompose == "coacd":
            link.convex_parts, link.convex_method = convex_decompose(
                link.mesh, params, derive_seed(seed, "articulated-coacd", link.name))
        else:
            link.convex_parts, link.convex_method = [convex_hull_mesh(link.mesh.vertices, 1e-4)], "convex_hull"
    record: dict[str, Any] = {"method": decompose}
    if decompose == "coacd":
        record.update(asdict(params), seed=int(seed))
    return record


def decompose_links(folder: str | Path, params: CoacdParams = CoacdParams(), seed: int = 0) -> dict[str, Any]:
    """Re-decompose every link of a written folder with CoACD (in place, atomically).

    Each link's closed surface ``meshes/<link>.obj`` is split into convex parts
    (``meshes/<link>/convex_NNN.obj``; a link whose CoACD run fails gets its convex hull), the
    URDF collisions and ``articulation.json`` are rewritten to list them. Per-link seeds derive
    from ``seed`` and the link name.

    Returns:
        The new ``articulation.json`` content.
    """
    folder = Path(folder)
    obj, meta = read_object(folder)
    record = decompose_all(obj, "coacd", params, seed)
    return write_object(obj, folder, float(meta["density_kg_m3"]), record)
