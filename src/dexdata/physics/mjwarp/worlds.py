"""N worlds of one MuJoCo Warp model: objects of different convex-part counts in fixed geom slots.

The mujoco backend compiles one ``MjModel`` per hand and object geometry
(:mod:`dexdata.physics.mujoco.model`). A MuJoCo Warp call steps N worlds of **one** model, so the
object body gets ``slots`` mesh geoms (K), and every world picks its own object through MuJoCo
Warp's batched model fields (arrays with a leading world dimension, ``worldid % B`` indexing):

* ``geom_dataid`` (batched in MuJoCo Warp 3.17: a mesh geom whose dataid is -1 is absent from that
  world, ``collision_driver._mesh_missing``): slot k of world w collides mesh k of its object, the
  slots past the object's part count are -1 (no contact, no broadphase pair);
* the slot geoms' ``geom_pos`` / ``geom_quat`` (MuJoCo moves a mesh geom to the mesh's inertial
  frame), ``geom_size``, ``geom_aabb``, ``geom_rbound`` (the broadphase bounds);
* the object body's ``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``,
  ``body_invweight0`` and its free joint's ``dof_invweight0`` (the contact regulariser uses them);
* the hand base body's ``body_pos`` / ``body_quat`` (the item's base pose).

Every one of these values is read from the CPU backend's own compiled model of that object
(``MujocoRollout.compiled`` / ``MujocoGraspTest.compiled``), and the combined model holds every
object's part meshes built with the same builder (``model.hull_vertices``), checked vertex for
vertex against the per-object model, so world w is the mujoco backend's model of its item.
The batch dimension B of these fields is fixed per backend (``worlds_per_call``), not the number
of worlds of a call: MuJoCo Warp bakes B into its kernels (``worldid % B``), a fixed B compiles
them once.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dexdata.physics.mujoco import model as mjm

BODY_FIELDS = ("body_mass", "body_ipos", "body_iquat", "body_inertia", "body_invweight0")
SLOT_FIELDS = ("geom_dataid", "geom_pos", "geom_quat", "geom_size", "geom_aabb", "geom_rbound")
DOF_FIELDS = ("dof_invweight0",)
BASE_FIELDS = POSED_FIELDS = ("body_pos", "body_quat")  # per-world body poses (a base, a welded root)
BATCHED_FIELDS = BODY_FIELDS + SLOT_FIELDS + DOF_FIELDS + BASE_FIELDS
MESH_PREFIX = "dexdata_slot_object"
FILLER_PART_M = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]], np.float64)  # an unused slot's mesh


@dataclass(frozen=True)
class ObjectModel:
    """One object's compiled CPU model (the mujoco backend's) and where its object lives in it."""

    model: mujoco.MjModel
    obj_body: int

    @property
    def part_geoms(self) -> np.ndarray:
        adr, num = int(self.model.body_geomadr[self.obj_body]), int(self.model.body_geomnum[self.obj_body])
        return np.arange(adr, adr + num)

    @property
    def dof_adr(self) -> int:
        return int(self.model.body_dofadr[self.obj_body])


@dataclass
class SlotModel:
    """The combined CPU model of a call (hand, table, an object body of K slots, every object's
    meshes), and the per-world values of :data:`BATCHED_FIELDS` (leading dimension B)."""

    model: mujoco.MjModel
    obj_body: int
    base_body: int
    slots: int
    fields: dict[str, np.ndarray]
    nworld: int

    def put(self, mjw):
        """The MuJoCo Warp model on the current warp device, the batched fields filled in."""
        batch = len(next(iter(self.fields.values())))
        model = mjw.put_model(self.model, batch_sizes={f: batch for f in self.fields})
        for name, values in self.fields.items():
            getattr(model, name).assign(values)
        return model


def distinct_objects(parts_per_world: Sequence[Sequence[np.ndarray]], object_model: Callable[[int], ObjectModel]
                     ) -> tuple[list[ObjectModel], list[list[np.ndarray]], list[int]]:
    """(the distinct objects' CPU models, their parts, per world the index of its object): worlds
    with the same parts (``model.parts_key``) share an object; ``object_model(w)`` compiles the
    object of world w."""
    keys: dict[str, int] = {}
    objects, parts, world_object = [], [], []
    for w, p in enumerate(parts_per_world):
        k = mjm.parts_key(p)
        if k not in keys:
            keys[k] = len(objects)
            objects.append(object_model(w))
            parts.append(list(p))
        world_object.append(keys[k])
    return objects, parts, world_object


def _mesh_name(obj: int, part: int) -> str:
    return f"{MESH_PREFIX}{obj}_part{part}"


def slot_model(build_spec: Callable[[Sequence[np.ndarray]], mujoco.MjSpec], objects: Sequence[ObjectModel],
               parts: Sequence[Sequence[np.ndarray]], world_object: Sequence[int], base_poses: Sequence[np.ndarray],
               base_body_name: str, slots: int, batch: int, what: str) -> SlotModel:
    """The combined model of one call.

    Args:
        build_spec: parts -> the spec the CPU backend compiles for an object of those parts
            (hand, table, options, the object body named ``model.OBJECT_NAME``).
        objects: the distinct objects' CPU models; ``parts``: their convex parts (object frame, m).
        world_object: per world, the index of its object; ``base_poses``: per world, the (4, 4)
            pose of the hand's base body ``base_body_name``.
        slots: K, the object body's mesh slots (>= every object's part count).
        batch: B, the leading dimension of the batched fields (>= the number of worlds).
    """
    nworld = len(world_object)
    if nworld > batch:
        raise ValueError(f"{nworld} worlds > the batch size {batch} of the batched model fields")
    fill = [next((p[k] for p in parts if len(p) > k), FILLER_PART_M) for k in range(slots)]
    spec = build_spec(fill)
    for j, obj_parts in enumerate(parts):
        for i, v in enumerate(obj_parts):
            hull = mjm.hull_vertices(np.asarray(v, np.float64))  # the builder's own hull (add_object's)
            spec.add_mesh(name=_mesh_name(j, i), uservert=hull.ravel().tolist())
    m = mjm.compile_spec(spec, what)
    obj_body = m.body(mjm.OBJECT_NAME).id
    base_body = m.body(base_body_name).id
    geoms = np.arange(m.body_geomadr[obj_body], m.body_geomadr[obj_body] + m.body_geomnum[obj_body])
    if len(geoms) != slots:
        raise RuntimeError(f"{what}: the object body has {len(geoms)} geoms, expected {slots} slots")
    dof = int(m.body_dofadr[obj_body])
    mesh_ids = [[m.mesh(_mesh_name(j, i)).id for i in range(len(p))] for j, p in enumerate(parts)]
    for j, o in enumerate(objects):
        _check_meshes(m, mesh_ids[j], o, what)
    fields = {f: _tiled(m, f, batch) for f in BATCHED_FIELDS}
    # worlds past nworld are never stepped: they repeat the last world (any valid values)
    of_world = np.asarray(list(world_object) + [world_object[-1]] * (batch - nworld), np.int64)
    for j, o in enumerate(objects):
        worlds = np.nonzero(of_world == j)[0]
        if not len(worlds):
            continue
        for f in BODY_FIELDS:
            fields[f][worlds, obj_body] = getattr(o.model, f)[o.obj_body]
        for f in DOF_FIELDS:
            fields[f][worlds, dof:dof + 6] = getattr(o.model, f)[o.dof_adr:o.dof_adr + 6]
        own = o.part_geoms
        used = geoms[:len(own)]
        for f in SLOT_FIELDS[1:]:
            fields[f][np.ix_(worlds, used)] = getattr(o.model, f)[own].reshape(len(own), *fields[f].shape[2:])
        fields["geom_dataid"][np.ix_(worlds, used)] = mesh_ids[j]
        fields["geom_dataid"][np.ix_(worlds, geoms[len(own):])] = -1
    poses = np.stack([np.asarray(p, np.float64) for p in base_poses]
                     + [np.asarray(base_poses[-1], np.float64)] * (batch - nworld))
    fields["body_pos"][:, base_body] = poses[:, :3, 3]
    xyzw = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    fields["body_quat"][:, base_body] = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    return SlotModel(m, obj_body, base_body, slots, fields, nworld)


def _tiled(m: mujoco.MjModel, name: str, batch: int) -> np.ndarray:
    """A model field with a leading world dimension B (MuJoCo Warp's layout: geom_aabb (n, 2, 3))."""
    a = np.asarray(getattr(m, name))
    if name == "geom_aabb":
        a = a.reshape(-1, 2, 3)
    if name == "body_invweight0":
        a = a.reshape(-1, 2)
    return np.broadcast_to(a, (batch, *a.shape)).copy()


def _check_meshes(m: mujoco.MjModel, ids: Sequence[int], o: ObjectModel, what: str) -> None:
    """The combined model's meshes of an object are the CPU model's, vertex for vertex."""
    own = o.model.geom_dataid[o.part_geoms]
    if len(own) != len(ids):
        raise RuntimeError(f"{what}: {len(ids)} meshes for an object of {len(own)} parts")
    for a, b in zip(ids, own):
        va = m.mesh_vert[m.mesh_vertadr[a]:m.mesh_vertadr[a] + m.mesh_vertnum[a]]
        vb = o.model.mesh_vert[o.model.mesh_vertadr[b]:o.model.mesh_vertadr[b] + o.model.mesh_vertnum[b]]
        if va.shape != vb.shape or not np.array_equal(va, vb):
            raise RuntimeError(f"{what}: mesh {a} of the combined model differs from the CPU model's mesh {b}")


def static_geoms(m: mujoco.MjModel) -> np.ndarray:
    """The geoms MuJoCo Warp treats as static (``smooth._geom_local_to_global``): on a body welded
    to the world and not below a mocap body."""
    return np.nonzero((m.body_weldid[m.geom_bodyid] == 0) & (m.body_mocapid[m.body_rootid[m.geom_bodyid]] < 0))[0]


def static_geom_poses(m: mujoco.MjModel, fields: dict[str, np.ndarray],
                      n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the static geoms, their (n, G, 3) world positions, (n, G, 3, 3) orientations) in each of the
    first ``n`` worlds of the batched pose ``fields``: MuJoCo Warp poses a geom of a body welded to
    the world once, in ``put_data`` (from the one ``MjData`` it is given, every world alike), and
    never again, so the welded root's geoms are posed here per world (``mj_kinematics``) and
    written into the data."""
    static = static_geoms(m)
    scratch = copy.deepcopy(m)
    d = mujoco.MjData(scratch)
    pos = np.zeros((n, len(static), 3))
    mat = np.zeros((n, len(static), 3, 3))
    for w in range(n):
        for f in POSED_FIELDS:
            getattr(scratch, f)[:] = fields[f][w]
        mujoco.mj_kinematics(scratch, d)  # static geoms do not depend on qpos
        pos[w] = d.geom_xpos[static]
        mat[w] = d.geom_xmat[static].reshape(-1, 3, 3)
    return static, pos, mat
