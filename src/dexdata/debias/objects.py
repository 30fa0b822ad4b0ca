"""What the debias stage reads of the object assets: point clouds and the scenes proposals go in.

Object folders are ``assets/objects/<object_id>`` (:data:`dexdata.paths.OBJECT_DIR`): the folder
name is the object id. The point cloud is ``points/points.npy``, (N, 6) float32 surface points and
outward unit normals at UNIT radius in the object frame (written by
:func:`dexdata.assets.stage.sample_object_points`); multiply the points by ``scale_m`` for metres.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pyarrow.parquet as pq

from dexdata.debias import schema
from dexdata.errors import AssetError, ConfigError, DexdataError
from dexdata.io import read_json
from dexdata.objects.folders import POINTS_FILE, POSES_FILE
from dexdata.paths import STATUS_JSON

SCENE_KINDS = ("table", "free")


def object_dirs_by_id(object_dirs: Iterable[str | Path]) -> dict[str, Path]:
    """Object id (the folder name) -> folder, sorted by id; the same id twice is an error."""
    out: dict[str, Path] = {}
    for d in map(Path, object_dirs):
        if d.name in out and out[d.name].resolve() != d.resolve():
            raise DexdataError(f"object {d.name!r}: two folders given ({out[d.name]} and {d})")
        out[d.name] = d
    return dict(sorted(out.items()))


def points_path(object_dir: str | Path) -> Path:
    return Path(object_dir) / "points" / POINTS_FILE


def load_unit_points(object_dir: str | Path) -> np.ndarray:
    """(N, 6) float64 points and unit normals at unit radius, object frame.

    Raises AssetError (stage ``debias``) naming the file when it is missing, unreadable, not
    (N, 6) with N >= 1, or not finite.
    """
    path = points_path(object_dir)
    if not path.is_file():
        raise AssetError(path, "debias", f"object {Path(object_dir).name!r}: point cloud not found "
                                         "(run the asset stage's points step first)")
    try:
        cloud = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise AssetError(path, "debias", f"point cloud is not a readable .npy array: {e}") from None
    if cloud.ndim != 2 or cloud.shape[0] == 0 or cloud.shape[1] < 6:
        raise AssetError(path, "debias", f"point cloud has shape {cloud.shape}, expected (N, 6) with N >= 1")
    cloud = cloud[:, :6].astype(np.float64)
    if not np.all(np.isfinite(cloud)):
        raise AssetError(path, "debias", "point cloud has non-finite values")
    return cloud


class PointClouds:
    """Unit point clouds of a set of object folders, loaded on first use and kept.

    Args:
        object_dirs: the ``assets/objects/<id>`` folders (any order; ids must be unique).
    """
    def __init__(self, object_dirs: Iterable[str | Path]):
        self.dirs = object_dirs_by_id(object_dirs)
        self._cache: dict[str, np.ndarray] = {}
        self._spacing: dict[str, float] = {}

    def __contains__(self, object_id: str) -> bool:
        return object_id in self.dirs

    @property
    def object_ids(self) -> list[str]:
        return list(self.dirs)

    def unit(self, object_id: str, where: str = "") -> np.ndarray:
        """(N, 6) unit cloud of ``object_id``; DexdataError naming ``where`` for an unknown id."""
        if object_id not in self.dirs:
            known = ", ".join(list(self.dirs)[:5]) + (", ..." if len(self.dirs) > 5 else "")
            prefix = f"{where}: " if where else ""
            raise DexdataError(f"{prefix}object {object_id!r} is not among the {len(self.dirs)} given object "
                               f"folders ({known or 'none'})")
        if object_id not in self._cache:
            self._cache[object_id] = load_unit_points(self.dirs[object_id])
        return self._cache[object_id]

    def num_points(self, object_id: str, where: str = "") -> int:
        return int(self.unit(object_id, where).shape[0])

    def unit_spacing(self, object_id: str, where: str = "") -> float:
        """Median nearest-neighbour distance of the unit cloud (multiply by the scale for metres)."""
        if object_id not in self._spacing:
            self._spacing[object_id] = median_point_spacing(self.unit(object_id, where)[:, :3])
        return self._spacing[object_id]


def median_point_spacing(points: np.ndarray) -> float:
    """Median over points (N, 3) of the distance to the nearest other point (0 for one point)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if len(pts) < 2:
        return 0.0
    d, _ = cKDTree(pts).query(pts, k=2)
    return float(np.median(d[:, 1]))


def _status(step_dir: Path, name: str) -> dict:
    path = step_dir / name
    if not path.is_file():
        raise AssetError(path, "debias", "asset step status not found (run the asset stage first)")
    return read_json(path)


def scene_rows(object_dirs: Sequence[str | Path], scales_m: Sequence[float], scene: str,
               poses_per_scale: int) -> list[dict]:
    """The scenes (object, scale, pose) a proposal can be placed in, as rows of :data:`SCENES`.

    The same selection as the seed stage (:func:`dexdata.objects.items.shard_items`): objects whose
    ``prepared`` and ``stable`` steps are ``ok``; per configured scale, the first
    ``poses_per_scale`` stable poses in file order (most probable first) in table-top scenes, or
    one identity pose (``pose_id`` -1) in free space. Objects without any scene are left out.
    """
    if scene not in SCENE_KINDS:
        raise ConfigError(f"scene: expected one of {SCENE_KINDS}, got {scene!r}")
    if int(poses_per_scale) < 1:
        raise ConfigError(f"poses_per_scale: expected a positive integer, got {poses_per_scale!r}")
    rows = []
    for object_id, d in object_dirs_by_id(object_dirs).items():
        prep = _status(d / "prepared", STATUS_JSON["prepared"])
        if prep.get("status") != "ok":
            continue
        if scene == "free":
            for s in scales_m:
                rows.append({"object_id": object_id, "scale_m": float(s), "pose_id": -1, "scene": scene,
                             "object_pos_world_m": [0.0, 0.0, 0.0], "object_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0]})
            continue
        stable = _status(d / "stable", STATUS_JSON["stable"])
        if stable.get("status") != "ok":
            continue
        poses_file = d / "stable" / POSES_FILE
        if not poses_file.is_file():
            raise AssetError(poses_file, "debias", "stable poses table not found")
        poses = pq.read_table(poses_file).to_pylist()
        for s in scales_m:
            good = [p for p in poses if abs(float(p["scale_m"]) - float(s)) < 1e-9 and p["stable"]]
            for p in good[: int(poses_per_scale)]:
                rows.append({"object_id": object_id, "scale_m": float(s), "pose_id": int(p["pose_id"]),
                             "scene": scene, "object_pos_world_m": [float(v) for v in p["pos_table_m"]],
                             "object_quat_wxyz_world": [float(v) for v in p["quat_wxyz_table"]]})
    return rows


def scenes_table(object_dirs: Sequence[str | Path], scales_m: Sequence[float], scene: str,
                 poses_per_scale: int):
    """:func:`scene_rows` as a validated :data:`dexdata.debias.schema.SCENES` table."""
    return schema.to_table(scene_rows(object_dirs, scales_m, scene, poses_per_scale), schema.SCENES)
