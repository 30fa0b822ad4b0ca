"""Training sets for DexSimple from grasp / demonstration tables and object point clouds.

Every pose belongs to an *item* (object, scale, stable pose). The item's point cloud is the
object's 1024-point cloud (``assets/objects/<id>/points/points.npy``, unit radius, object frame)
scaled and rotated into the object-centred frame (world axes, origin at the object's origin), so
point ``k`` of an item is point ``k`` of its object in every scale and pose (the index the debias
condition uses). Poses are encoded with :class:`~dexdata.model.pose.PoseCodec` in the same frame.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch
from scipy.spatial.transform import Rotation

from dexdata.errors import DexdataError
from dexdata.grasp.articulation import ArticulatedCloud
from dexdata.model.pose import PoseCodec
from dexdata.objects import folders

ItemKey = tuple[str, float, int]


class TrainingDataError(DexdataError):
    """A training table or its point clouds cannot be used (names the file and the reason)."""


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1, 4)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()


def load_points_obj(object_dir: str | Path) -> np.ndarray:
    """(N, 3) unit-radius surface points of one object, object frame."""
    path = Path(object_dir) / "points" / folders.POINTS_FILE
    if not path.is_file():
        raise TrainingDataError(f"{path}: object point cloud is missing (run the asset stage)")
    cloud = np.load(path)
    if cloud.ndim != 2 or cloud.shape[1] < 3 or not np.isfinite(cloud).all():
        raise TrainingDataError(f"{path}: not an (N, >=3) finite point array")
    return cloud[:, :3].astype(np.float64)


def posed_points(points_obj: np.ndarray, scale_m: float, object_quat_wxyz_world) -> np.ndarray:
    """Object-centred points of one item: R_world_obj @ (scale * p)."""
    return (quat_wxyz_to_matrix(object_quat_wxyz_world)[0] @ (scale_m * points_obj).T).T


@dataclass
class PoseSet:
    """Encoded poses and their items' point clouds, on one device."""

    items: list[ItemKey]
    object_pos_world_m: np.ndarray  # (I, 3)
    object_quat_wxyz_world: np.ndarray  # (I, 4)
    points_objc_m: torch.Tensor  # (I, N, 3)
    item_index: torch.Tensor  # (M,) long
    x: torch.Tensor  # (M, F, D) normalised poses
    point_index: torch.Tensor | None  # (M,) long associated points, or None
    # articulation (:func:`articulation_pose_set`); None for lift sets
    network_points: torch.Tensor | None = None  # (I, N, 4) the network's input: points + part label
    contact_points_objc_m: torch.Tensor | None = None  # (I, N/2, 3) the moving part's points
    task: torch.Tensor | None = None  # (I, 5) joint type and target direction per item

    @property
    def net_points(self) -> torch.Tensor:
        """(I, N, C) what the PointNet reads: the points, or points with the part label."""
        return self.points_objc_m if self.network_points is None else self.network_points

    @property
    def contact_points(self) -> torch.Tensor:
        """(I, N', 3) the points the contact-distance loss measures to (the moving part's, or all)."""
        return self.points_objc_m if self.contact_points_objc_m is None else self.contact_points_objc_m

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def digest(self) -> str:
        """sha256 of the encoded poses, items and point indices (what a checkpoint was trained on)."""
        h = hashlib.sha256()
        h.update(repr(self.items).encode())
        h.update(self.x.detach().cpu().numpy().astype(np.float32).tobytes())
        h.update(self.item_index.cpu().numpy().astype(np.int64).tobytes())
        if self.point_index is not None:
            h.update(self.point_index.cpu().numpy().astype(np.int64).tobytes())
        for extra in (self.network_points, self.task):
            if extra is not None:
                h.update(extra.detach().cpu().numpy().astype(np.float32).tobytes())
        return h.hexdigest()


def item_keys(table: pa.Table) -> list[ItemKey]:
    return list(zip(table.column("object_id").to_pylist(), map(float, table.column("scale_m").to_pylist()),
                    map(int, table.column("pose_id").to_pylist())))


def pose_set(table: pa.Table, object_dirs: dict[str, Path], codec: PoseCodec, device: str | torch.device = "cpu",
             point_index: np.ndarray | None = None, where: str = "training table",
             unit_clouds: dict[str, np.ndarray] | None = None) -> PoseSet:
    """Encode the key poses of a grasp-schema table (``where`` names it in errors).

    Point clouds are read from ``object_dirs[object_id]``, or taken from ``unit_clouds`` (object id ->
    (N, 3) unit-radius points, object frame) when given."""
    needed = ("object_id", "scale_m", "pose_id", "object_pos_world_m", "object_quat_wxyz_world",
              "root_pos_world_m", "root_quat_wxyz_world", "joint_pos_rad")
    missing = [c for c in needed if c not in table.column_names]
    if missing:
        raise TrainingDataError(f"{where}: columns {missing} are missing")
    keys = item_keys(table)
    items = sorted(set(keys))
    index = {k: i for i, k in enumerate(items)}
    obj_pos = np.asarray(table.column("object_pos_world_m").to_pylist(), float).reshape(-1, 3)
    obj_quat = np.asarray(table.column("object_quat_wxyz_world").to_pylist(), float).reshape(-1, 4)
    root_pos = np.asarray(table.column("root_pos_world_m").to_pylist(), float).reshape(-1, 3)
    root_quat = np.asarray(table.column("root_quat_wxyz_world").to_pylist(), float).reshape(-1, 4)
    q = np.asarray(table.column("joint_pos_rad").to_pylist(), float).reshape(len(keys), -1)
    if q.shape[1] != codec.num_joints:
        raise TrainingDataError(f"{where}: {q.shape[1]} joint values per pose, the hand has {codec.num_joints}")
    for name, arr in (("root_pos_world_m", root_pos), ("root_quat_wxyz_world", root_quat), ("joint_pos_rad", q)):
        bad = ~np.isfinite(arr).all(1)
        if bad.any():
            raise TrainingDataError(f"{where}: non-finite {name} in row {int(np.flatnonzero(bad)[0])}")
    first = {k: i for i, k in reversed(list(enumerate(keys)))}
    clouds, cache = [], {}
    for k in items:
        oid = k[0]
        if unit_clouds is not None and oid in unit_clouds:
            cache.setdefault(oid, np.asarray(unit_clouds[oid], np.float64)[:, :3])
        if oid not in object_dirs and oid not in cache:
            raise TrainingDataError(f"{where}: object {oid!r} has no asset folder among the inputs")
        if oid not in cache:
            cache[oid] = load_points_obj(object_dirs[oid])
        clouds.append(posed_points(cache[oid], k[1], obj_quat[first[k]]))
    if len({len(c) for c in clouds}) > 1:
        raise TrainingDataError(f"{where}: objects have point clouds of different sizes")
    item_idx = np.array([index[k] for k in keys], dtype=np.int64)
    f32 = dict(device=device, dtype=torch.float32)
    x = codec.encode(torch.as_tensor(root_pos - obj_pos, **f32),
                     torch.as_tensor(quat_wxyz_to_matrix(root_quat), **f32),
                     torch.as_tensor(q, **f32))[:, None, :]
    if point_index is not None:
        point_index = np.asarray(point_index, dtype=np.int64)
        if point_index.shape != (len(keys),):
            raise TrainingDataError(f"{where}: {point_index.shape} associated points for {len(keys)} poses")
    return PoseSet(items=items, object_pos_world_m=np.stack([obj_pos[first[k]] for k in items]) if items else np.zeros((0, 3)),
                   object_quat_wxyz_world=np.stack([obj_quat[first[k]] for k in items]) if items else np.zeros((0, 4)),
                   points_objc_m=torch.as_tensor(np.stack(clouds) if clouds else np.zeros((0, 1, 3)), **f32),
                   item_index=torch.as_tensor(item_idx, device=device),
                   x=x, point_index=None if point_index is None else torch.as_tensor(point_index, device=device))


ARTICULATION_COLUMNS = ("object_id", "root_pos_world_m", "root_quat_wxyz_world", "joint_pos_rad")


def articulation_pose_set(table: pa.Table, clouds: dict[str, ArticulatedCloud], tasks: dict[str, np.ndarray],
                          codec: PoseCodec, device: str | torch.device = "cpu", point_index: np.ndarray | None = None,
                          where: str = "articulation key poses") -> PoseSet:
    """Encode the key poses of an articulation key-pose table (:func:`dexdata.seed.schema.articulation_schema`).

    An articulated object stands at the world origin, so its object frame is the object-centred
    frame of the codec. Each object is one item (scale 1, pose -1): ``clouds[object_id]`` gives the
    network's points with the part label and the moving part's points (the contact loss's),
    ``tasks[object_id]`` the (5,) joint type and target direction."""
    missing = [c for c in ARTICULATION_COLUMNS if c not in table.column_names]
    if missing:
        raise TrainingDataError(f"{where}: columns {missing} are missing")
    ids = table.column("object_id").to_pylist()
    unknown = sorted(set(ids) - set(clouds))
    if unknown:
        raise TrainingDataError(f"{where}: articulated objects {unknown[:3]} have no folder among the inputs")
    items = sorted({(o, 1.0, -1) for o in ids})
    index = {k[0]: i for i, k in enumerate(items)}
    root_pos = np.asarray(table.column("root_pos_world_m").to_pylist(), float).reshape(-1, 3)
    root_quat = np.asarray(table.column("root_quat_wxyz_world").to_pylist(), float).reshape(-1, 4)
    q = np.asarray(table.column("joint_pos_rad").to_pylist(), float).reshape(len(ids), -1)
    if q.shape[1] != codec.num_joints:
        raise TrainingDataError(f"{where}: {q.shape[1]} joint values per pose, the hand has {codec.num_joints}")
    for name, arr in (("root_pos_world_m", root_pos), ("root_quat_wxyz_world", root_quat), ("joint_pos_rad", q)):
        bad = ~np.isfinite(arr).all(1)
        if bad.any():
            raise TrainingDataError(f"{where}: non-finite {name} in row {int(np.flatnonzero(bad)[0])}")
    f32 = dict(device=device, dtype=torch.float32)
    x = codec.encode(torch.as_tensor(root_pos, **f32), torch.as_tensor(quat_wxyz_to_matrix(root_quat), **f32),
                     torch.as_tensor(q, **f32))[:, None, :]
    if point_index is not None:
        point_index = np.asarray(point_index, dtype=np.int64)
        if point_index.shape != (len(ids),):
            raise TrainingDataError(f"{where}: {point_index.shape} associated points for {len(ids)} poses")
    objs = [clouds[k[0]] for k in items]
    n_items = len(items)
    return PoseSet(items=items, object_pos_world_m=np.zeros((n_items, 3)),
                   object_quat_wxyz_world=np.tile([1.0, 0.0, 0.0, 0.0], (n_items, 1)),
                   points_objc_m=torch.as_tensor(np.stack([c.points_obj_m for c in objs]) if objs
                                                 else np.zeros((0, 2, 3)), **f32),
                   item_index=torch.as_tensor(np.array([index[o] for o in ids], np.int64), device=device),
                   x=x, point_index=None if point_index is None else torch.as_tensor(point_index, device=device),
                   network_points=torch.as_tensor(np.stack([c.features() for c in objs]) if objs
                                                  else np.zeros((0, 2, 4)), **f32),
                   contact_points_objc_m=torch.as_tensor(np.stack([c.points_obj_m[c.part_index] for c in objs])
                                                         if objs else np.zeros((0, 1, 3)), **f32),
                   task=torch.as_tensor(np.stack([tasks[k[0]] for k in items]) if objs else np.zeros((0, 5)), **f32))
