"""Stable resting poses on a table, each checked in SAPIEN physics.

Candidates come from trimesh's quasi-static estimate (``compute_stable_poses``: the faces of the
convex hull the centre of mass projects into, with the probability of landing on each). Each
candidate is then dropped, in SAPIEN, from ``table_margin_m`` above a static table (top face at
z = 0), made of the object's CoACD convex parts, with the configured mass and friction, and
simulated for ``settle_time_s``. It is stable when the centre of mass moved less than
``max_translation_m`` and the object turned less than ``max_rotation_deg``.

Frames: ``_obj`` is the object frame (the normalised mesh's frame, times the scale);
``_table`` is the table frame (z up, table top at z = 0, origin under the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.sim.physx import (
    SimParams, add_convex_object, add_table, from_config, make_scene, rotation_angle_deg,
)


@dataclass(frozen=True)
class StableParams:
    max_poses: int = 4
    min_probability: float = 0.02
    table_margin_m: float = 0.0005
    settle_time_s: float = 1.0
    max_translation_m: float = 0.01
    max_rotation_deg: float = 5.0
    object_mass_kg: float = 0.1
    static_friction: float = 0.5
    dynamic_friction: float = 0.5

    @classmethod
    def from_config(cls, cfg: dict) -> "StableParams":
        return from_config(cls, cfg)


@dataclass(frozen=True)
class PoseCheck:
    """One candidate resting pose and what the simulation made of it."""

    pose_id: int
    transform_table: np.ndarray  # (4, 4) object frame -> table frame, resting on z = 0
    probability: float
    translation_m: float
    rotation_deg: float
    stable: bool

    @property
    def quat_wxyz(self) -> np.ndarray:
        x, y, z, w = Rotation.from_matrix(self.transform_table[:3, :3]).as_quat()
        q = np.array([w, x, y, z])
        return q if q[0] >= 0 else -q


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


def settle(
    parts_obj_m: list[np.ndarray], transform_table: np.ndarray, params: StableParams, sim: SimParams,
) -> tuple[float, float]:
    """Drop the object in the given pose; return (centre-of-mass travel m, rotation deg)."""
    scene = make_scene(sim)
    material = sapien.physx.PhysxMaterial(params.static_friction, params.dynamic_friction, 0.0)
    add_table(scene, material)
    start = transform_table.copy()
    start[2, 3] += params.table_margin_m
    x, y, z, w = Rotation.from_matrix(start[:3, :3]).as_quat()
    pose = sapien.Pose(p=start[:3, 3].astype(np.float32), q=np.array([w, x, y, z], np.float32))
    body = add_convex_object(scene, parts_obj_m, material, params.object_mass_kg, pose)

    def com_and_quat():
        p = body.entity_pose * body.cmass_local_pose
        return np.asarray(p.p, np.float64), np.asarray(body.entity_pose.q, np.float64)

    com0, q0 = com_and_quat()
    for _ in range(int(round(params.settle_time_s / sim.timestep_s))):
        scene.step()
    com1, q1 = com_and_quat()
    if not (np.all(np.isfinite(com1)) and np.all(np.isfinite(q1))):
        return float("inf"), float("inf")
    # the initial drop of table_margin_m is not motion of a stable pose
    travel = com1 - com0
    travel[2] += params.table_margin_m
    return float(np.linalg.norm(travel)), rotation_angle_deg(q0, q1)


def check_stable_poses(
    mesh_obj_m: trimesh.Trimesh, parts_obj_m: list[np.ndarray], params: StableParams, sim: SimParams,
    candidates: list[tuple[np.ndarray, float]] | None = None,
) -> list[PoseCheck]:
    """Candidate poses of an object at one scale, each simulated (see the module docstring).

    ``candidates`` (from :func:`candidate_poses`, e.g. computed once at unit scale and scaled with
    :func:`scale_candidates`) default to the candidates of ``mesh_obj_m``.
    """
    if candidates is None:
        candidates = candidate_poses(mesh_obj_m, params)
    checks = []
    for pose_id, (t, prob) in enumerate(candidates):
        travel, turn = settle(parts_obj_m, t, params, sim)
        stable = travel < params.max_translation_m and turn < params.max_rotation_deg
        checks.append(PoseCheck(pose_id, t, prob, travel, turn, bool(stable)))
    return checks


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
