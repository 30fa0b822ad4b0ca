"""Headless SAPIEN (PhysX CPU) scenes with the paper's simulator parameters.

Physics only: no renderer, no visual shapes, so nothing here needs a Vulkan device.
SAPIEN keeps its shape/body/scene configs process-global; :func:`make_scene` sets them from the
arguments right before creating the scene, so a scene's parameters are always the ones passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien

from dexdata.config import from_config
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class SimParams:
    """Simulator parameters (defaults: the Dex1B appendix table)."""

    timestep_s: float = 0.01
    solver_position_iterations: int = 30
    solver_velocity_iterations: int = 1
    contact_offset_m: float = 0.001

    @classmethod
    def from_config(cls, cfg: dict) -> "SimParams":
        return from_config(cls, cfg)


def make_scene(params: SimParams) -> sapien.Scene:
    """A new physics-only scene (gravity -z, enhanced determinism on)."""
    sapien.physx.set_shape_config(contact_offset=params.contact_offset_m, rest_offset=0.0)
    sapien.physx.set_body_config(
        solver_position_iterations=params.solver_position_iterations,
        solver_velocity_iterations=params.solver_velocity_iterations,
    )
    sapien.physx.set_scene_config(enable_enhanced_determinism=True)
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    scene.set_timestep(params.timestep_s)
    return scene


def add_table(scene: sapien.Scene, material: sapien.physx.PhysxMaterial,
              half_size_m: tuple[float, float, float] = (1.0, 1.0, 0.05)) -> sapien.Entity:
    """A static box whose top face is the plane z = 0 of the world (the table frame)."""
    entity = sapien.Entity()
    entity.name = "table"
    body = sapien.physx.PhysxRigidStaticComponent()
    shape = sapien.physx.PhysxCollisionShapeBox(half_size=np.asarray(half_size_m, np.float32), material=material)
    body.attach(shape)
    entity.add_component(body)
    entity.set_pose(sapien.Pose(p=[0.0, 0.0, -half_size_m[2]]))
    scene.add_entity(entity)
    return entity


def add_convex_object(
    scene: sapien.Scene, parts_vertices_obj_m: list[np.ndarray], material: sapien.physx.PhysxMaterial,
    mass_kg: float, pose_world: sapien.Pose, name: str = "object",
) -> sapien.physx.PhysxRigidDynamicComponent:
    """A dynamic rigid body made of convex parts (vertices in the object frame, metres).

    Its mass is set to ``mass_kg``; the inertia keeps the shape's uniform-density distribution.
    """
    entity = sapien.Entity()
    entity.name = name
    body = sapien.physx.PhysxRigidDynamicComponent()
    for verts in parts_vertices_obj_m:
        shape = sapien.physx.PhysxCollisionShapeConvexMesh(
            vertices=np.ascontiguousarray(verts, dtype=np.float32),
            scale=np.ones(3, np.float32), material=material,
        )
        shape.set_density(1000.0)
        body.attach(shape)
    entity.add_component(body)
    entity.set_pose(pose_world)
    scene.add_entity(entity)
    auto_mass = float(body.mass)
    if auto_mass > 0:
        inertia = np.asarray(body.inertia, dtype=np.float64) * (mass_kg / auto_mass)
        body.set_mass(mass_kg)
        body.set_inertia(inertia.astype(np.float32))
    return body


def pose_from_matrix(matrix: np.ndarray) -> sapien.Pose:
    """A sapien.Pose from a 4x4 homogeneous transform."""
    quat_xyzw = Rotation.from_matrix(matrix[:3, :3]).as_quat()
    return sapien.Pose(p=matrix[:3, 3].astype(np.float32),
                       q=np.array([quat_xyzw[3], *quat_xyzw[:3]], dtype=np.float32))


def rotation_angle_deg(q1_wxyz: np.ndarray, q2_wxyz: np.ndarray) -> float:
    """Angle (degrees) of the relative rotation between two unit quaternions."""
    d = abs(float(np.dot(np.asarray(q1_wxyz, np.float64), np.asarray(q2_wxyz, np.float64))))
    return float(np.degrees(2.0 * np.arccos(min(1.0, d))))
