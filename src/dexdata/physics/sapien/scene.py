"""Headless SAPIEN 3 (PhysX CPU) scenes with the paper's simulator parameters.

Physics only: no renderer, no visual shapes, so nothing here needs a Vulkan device.
SAPIEN keeps its shape/body/scene configs process-global; :func:`make_scene` sets them from the
arguments right before creating the scene, so a scene's parameters are always the ones passed in.

Also the parsed-URDF cache (:func:`build_urdf`): a URDF is parsed once per process and file
version into a SAPIEN articulation builder, and every scene's hand or object is built from it
(see docs/simulate.md, "Determinism and scene reuse").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from dexdata.physics.cache import file_key, remember
from dexdata.physics.params import SimParams

_builders: dict[tuple, Any] = {}  # (URDF file key, fix_root_link, material) -> articulation builder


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


def shape_extent(shape) -> float:
    """The farthest point [m] of a collision shape from its link's origin (inf for a shape type
    this does not know)."""
    pose = shape.local_pose
    t = np.asarray(pose.p, np.float64)
    physx = sapien.physx
    if isinstance(shape, physx.PhysxCollisionShapeSphere):
        return float(np.linalg.norm(t) + shape.radius)
    if isinstance(shape, (physx.PhysxCollisionShapeCapsule, physx.PhysxCollisionShapeCylinder)):
        return float(np.linalg.norm(t) + shape.half_length + shape.radius)
    if isinstance(shape, physx.PhysxCollisionShapeBox):
        return float(np.linalg.norm(t) + np.linalg.norm(np.asarray(shape.half_size, np.float64)))
    if isinstance(shape, (physx.PhysxCollisionShapeConvexMesh, physx.PhysxCollisionShapeTriangleMesh)):
        verts = np.asarray(shape.get_vertices(), np.float64) * np.asarray(shape.get_scale(), np.float64)
        rot = pose.to_transformation_matrix()[:3, :3]
        return float(np.linalg.norm(verts @ rot.T + t, axis=1).max()) if len(verts) else float(np.linalg.norm(t))
    return float("inf")


# -- parsed-URDF cache ----------------------------------------------------------------------------
def build_urdf(scene: sapien.Scene, urdf: Path, fix_root_link: bool, material: tuple[float, float, float] | None):
    """Build ``urdf`` into ``scene`` as SAPIEN's ``URDFLoader.load`` does (one articulation), from
    an articulation builder parsed once per file version, root fixing and material.

    Parsing (SAPIEN's Python URDF reader) is most of a load (7.5 of 8.8 ms for the Shadow hand);
    a builder builds the same entities, shapes and joints into any scene, so the scene is as
    fresh as one from a new loader (the A/B of docs/simulate.md: field-for-field identical
    rollouts). Returns the ``PhysxArticulation``, or None when the file has no articulation."""
    key = (file_key(urdf), bool(fix_root_link), None if material is None else tuple(map(float, material)))
    builder = _builders.get(key)
    if builder is None:
        loader = scene.create_urdf_loader()
        loader.fix_root_link = bool(fix_root_link)
        if material is not None:
            loader.set_material(*material)
        articulations, actors, _cameras = loader.parse(str(urdf))
        if len(articulations) > 1 or actors:
            raise Exception("URDF contains multiple objects, call load_multiple instead")  # as URDFLoader.load
        if not articulations:
            return None
        builder = remember(_builders, key, articulations[0])
    builder.set_scene(scene)
    try:
        return builder.build()
    finally:
        builder.scene = None  # the cache does not keep the scene alive


class _CachingUrdfScene:
    """The scene as :func:`dexdata.physics.sapien.articulated.load_articulated` sees it: its
    ``create_urdf_loader()`` gives a loader whose ``load`` uses :func:`build_urdf`; everything
    else is the scene's."""

    def __init__(self, scene: sapien.Scene):
        self._scene = scene

    def create_urdf_loader(self) -> "_CachingUrdfLoader":
        return _CachingUrdfLoader(self._scene)

    def __getattr__(self, name):
        return getattr(self._scene, name)


class _CachingUrdfLoader:
    """The part of ``sapien.URDFLoader`` that ``load_articulated`` uses: ``fix_root_link``,
    ``set_material`` and ``load`` (one articulation)."""

    def __init__(self, scene: sapien.Scene):
        self.scene = scene
        self.fix_root_link = True  # URDFLoader's defaults
        self.material: tuple[float, float, float] | None = None

    def set_material(self, static_friction: float, dynamic_friction: float, restitution: float) -> None:
        self.material = (float(static_friction), float(dynamic_friction), float(restitution))

    def load(self, urdf_file: str):
        return build_urdf(self.scene, Path(urdf_file), self.fix_root_link, self.material)
