"""Stable resting poses on a table, each checked in physics (a :mod:`dexdata.physics` backend).

Candidates come from trimesh's quasi-static estimate (``compute_stable_poses``: the faces of the
convex hull the centre of mass projects into, with the probability of landing on each). Each
candidate is then dropped, in the backend's physics (SAPIEN by default), from ``table_margin_m``
above a static table (top face at z = 0), made of the object's CoACD convex parts, with the configured mass and friction, and
simulated for ``settle_time_s``. It is stable when the centre of mass moved less than
``max_translation_m`` and the object turned less than ``max_rotation_deg``.

Frames: ``_obj`` is the object frame (the normalised mesh's frame, times the scale);
``_table`` is the table frame (z up, table top at z = 0, origin under the object).

:func:`check_object_poses` is the asset stage's ``stable`` step (files in, files out; the
``check_object_poses`` rule), beside the other steps' :mod:`dexdata.assets.stage`, which imports
nothing of physics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
import trimesh

from dexdata.assets import schema
from dexdata.assets.stage import run_step
from dexdata.io import write_parquet
from dexdata.objects.folders import POSES_FILE, load_convex_parts, load_unit_mesh
from dexdata.physics.params import SimParams, StableParams
from dexdata.physics.registry import DEFAULT_BACKEND, make_backend
from dexdata.physics.tasks import pose_is_stable
from dexdata.physics.types import PoseCheck, SettleItem

__all__ = ["PoseCheck", "StableParams", "candidate_poses", "check_object_poses", "check_stable_poses",
           "scale_candidates"]


def candidate_poses(mesh_obj_m: trimesh.Trimesh, params: StableParams) -> list[tuple[np.ndarray, float]]:
    """Resting-pose candidates, most probable first: (4x4 object -> table transform, probability)."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh_obj_m, n_samples=1, sigma=0.0)
    order = np.argsort(-np.asarray(probs), kind="stable")
    out = []
    for i in order:
        if probs[i] < params.min_probability:
            continue
        t = np.array(transforms[i], dtype=np.float64)
        # put the origin over the table origin (x, y); keep the resting height
        t[:2, 3] = 0.0
        z_min = trimesh.transform_points(mesh_obj_m.vertices, t)[:, 2].min()
        t[2, 3] -= z_min
        out.append((t, float(probs[i])))
        if len(out) >= params.max_poses:
            break
    return out


def check_stable_poses(
    mesh_obj_m: trimesh.Trimesh, parts_obj_m: list[np.ndarray], params: StableParams, sim: SimParams,
    candidates: list[tuple[np.ndarray, float]] | None = None, backend: str = DEFAULT_BACKEND,
    engine_options: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[PoseCheck]:
    """Candidate poses of an object at one scale, each simulated (see the module docstring).

    ``candidates`` (from :func:`candidate_poses`, e.g. computed once at unit scale and scaled with
    :func:`scale_candidates`) default to the candidates of ``mesh_obj_m``. ``backend``: the physics
    backend's name (:func:`dexdata.physics.available_backends`), made with its entry of ``engine_options``;
    one batch of every candidate.
    """
    if candidates is None:
        candidates = candidate_poses(mesh_obj_m, params)
    items = [SettleItem(parts_obj_m, t) for t, _ in candidates]
    settled = make_backend(backend, engine_options).settle_poses(items, params, sim) if items else []
    return [PoseCheck(pose_id, t, prob, obs.translation_m, obs.rotation_deg, pose_is_stable(obs, params))
            for pose_id, ((t, prob), obs) in enumerate(zip(candidates, settled))]


def scale_candidates(candidates: list[tuple[np.ndarray, float]], scale: float) -> list[tuple[np.ndarray, float]]:
    """Candidates of the unit-radius object, for the object scaled by ``scale``.

    A resting pose does not depend on size: only the translation scales. Computing candidates once
    keeps the pose ids of every scale the same poses.
    """
    out = []
    for t, prob in candidates:
        t = t.copy()
        t[:3, 3] *= scale
        out.append((t, prob))
    return out


# -- the stable step --------------------------------------------------------------------------------
def check_object_poses(prepared_dir: str | Path, coacd_dir: str | Path, scales_m: list[float],
                       stable_cfg: dict[str, Any], sim_cfg: dict[str, Any],
                       out_dir: str | Path, backend: str = "sapien",
                       engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Resting poses for every scale, each checked in physics (``stable_poses.parquet``; ``backend``:
    the physics backend's name, :func:`dexdata.physics.available_backends`, made with its entry of
    ``engine_options``, :func:`dexdata.physics.engine_options`)."""
    def body(tmp: Path, upstream: dict[str, Any]) -> dict[str, Any]:
        object_id = upstream["object_id"]
        mesh = load_unit_mesh(prepared_dir)
        parts = load_convex_parts(coacd_dir)
        params, sim = StableParams.from_config(stable_cfg), SimParams.from_config(sim_cfg)
        rows, per_scale = [], {}
        unit_candidates = candidate_poses(mesh, params)
        for scale in scales_m:
            checks = check_stable_poses(mesh, [p * scale for p in parts], params, sim,
                                        candidates=scale_candidates(unit_candidates, scale), backend=backend,
                                        engine_options=engine_options)
            per_scale[f"{scale:g}"] = {"candidates": len(checks), "stable": sum(c.stable for c in checks)}
            for c in checks:
                rows.append({
                    "object_id": object_id, "scale_m": float(scale), "pose_id": c.pose_id,
                    "quat_wxyz_table": c.quat_wxyz.tolist(), "pos_table_m": c.transform_table[:3, 3].tolist(),
                    "probability": c.probability, "sim_translation_m": min(c.translation_m, 1e6),
                    "sim_rotation_deg": min(c.rotation_deg, 1e6), "stable": c.stable,
                })
        write_parquet(tmp / POSES_FILE, schema.to_table(rows, schema.STABLE_POSES))
        return {"per_scale": per_scale}

    return run_step("stable", out_dir, [(Path(prepared_dir), "prepared"), (Path(coacd_dir), "coacd")], body)
