"""Arrow schemas of the debias stage's tables (associated points, point counts, conditions, stats).

Frames and units follow :mod:`dexdata.grasp.schema`: ``_world`` is the scene frame (the table
frame, z up, table top at z = 0, with the object resting in stable pose ``pose_id``; the object
frame in free space, ``pose_id`` = -1); ``_obj`` is the object frame AT THE ROW'S SCALE (the unit
point cloud times ``scale_m``), so ``point_world = R(object_quat_wxyz_world) point_obj +
object_pos_world_m``. Point indices are rows of the object's point cloud
(``assets/objects/<id>/points/points.npy``, (N, 6) at unit radius); the same index names the same
surface point at every scale and pose, and it is the index of the point's PointNet feature f_p.

Tables:

- :data:`ASSOCIATED`: one row per grasp (key columns of the grasp table) with its associated point;
- :data:`POINT_COUNTS`: one row per object, how often each of its points is associated;
- :func:`conditions_schema`: one row per proposal to sample, with its object, scene and condition
  point (the debias stage's main output);
- :data:`SCENES`: the (object, scale, pose) scenes proposals are placed in;
- :data:`COVERAGE` and :data:`ENTROPY`: the before/after statistics of the report.
"""

from __future__ import annotations

import json
from typing import Any

import pyarrow as pa

from dexdata.tables import QUAT, VEC3, column, markdown, to_table, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"


def _schema(name: str, fields: list[pa.Field], extra_meta: dict[str, str] | None = None) -> pa.Schema:
    meta = {"dexdata.schema": name, "dexdata.schema_version": SCHEMA_VERSION, **(extra_meta or {})}
    return pa.schema(fields, metadata=meta)


KEY_FIELDS = [
    column("object_id", pa.string(), "", "object id (assets/objects.parquet)"),
    column("scale_m", pa.float64(), "m", "object scale"),
    column("pose_id", pa.int32(), "", "stable pose on the table; -1 in free space"),
    column("hand", pa.string(), "", "hand name"),
    column("grasp_id", pa.int64(), "", "the grasp's grasp_id within its (object, scale, pose, hand) group"),
]

ASSOCIATED = _schema("debias_associated", KEY_FIELDS + [
    column("point_index", pa.int32(), "", "associated point: row of the object's point cloud closest to the heading ray"),
    column("ray_distance_m", pa.float64(), "m", "distance of the associated point to the heading half-line"),
    column("along_ray_m", pa.float64(), "m",
       "signed distance of the point's projection along the heading from the palm centre (< 0: behind)"),
    column("point_obj_m", VEC3, "m", "associated point in the object frame at this scale"),
    column("palm_center_world_m", VEC3, "m", "palm centre (ray origin) in the world frame"),
    column("heading_world", VEC3, "", "unit heading direction (palm centre -> thumb/middle tip midpoint), world frame"),
])

POINT_COUNTS = _schema("debias_point_counts", [
    column("object_id", pa.string(), "", "object id"),
    column("num_points", pa.int32(), "", "points in the object's point cloud (N)"),
    column("num_successes", pa.int64(), "", "successful grasps of the object counted (over all scales and poses)"),
    column("num_points_associated", pa.int32(), "", "points associated with at least one success"),
    column("counts", pa.list_(pa.int64()), "", "(N,) how many successes each point is the associated point of"),
])

SCENES = _schema("debias_scenes", [
    column("object_id", pa.string(), "", "object id"),
    column("scale_m", pa.float64(), "m", "object scale"),
    column("pose_id", pa.int32(), "", "stable pose on the table (assets/.../stable_poses.parquet); -1 in free space"),
    column("scene", pa.string(), "", "table | free"),
    column("object_pos_world_m", VEC3, "m", "object origin in the world frame"),
    column("object_quat_wxyz_world", QUAT, "", "object orientation in the world frame"),
])

CONDITION_FIELDS = [
    column("proposal_id", pa.int64(), "", "index of the proposal in this table (0 .. num_proposals - 1)"),
    column("object_id", pa.string(), "", "object the proposal is for"),
    column("scale_m", pa.float64(), "m", "object scale of the proposal's scene"),
    column("pose_id", pa.int32(), "", "stable pose of the proposal's scene; -1 in free space"),
    column("scene", pa.string(), "", "table | free"),
    column("hand", pa.string(), "", "hand name"),
    column("object_pos_world_m", VEC3, "m", "object origin in the world frame"),
    column("object_quat_wxyz_world", QUAT, "", "object orientation in the world frame"),
    column("point_index", pa.int32(), "", "condition point: row of the object's point cloud (index of its feature f_p)"),
    column("point_obj_m", VEC3, "m", "condition point in the object frame at this scale"),
    column("point_world_m", VEC3, "m", "condition point in the world frame"),
    column("point_count", pa.int64(), "", "successes of this object whose associated point is this point"),
    column("point_probability", pa.float64(), "",
       "probability this point had of being drawn for this scene (inverse frequency over its candidates)"),
    column("object_successes", pa.int64(), "", "successes of this object counted for the allocation"),
    column("object_proposals", pa.int64(), "", "proposals allocated to this object"),
]


def conditions_schema(params: dict[str, Any] | None = None) -> pa.Schema:
    """The conditions table's schema; ``params`` (JSON-able) are stored as ``dexdata.debias_params``."""
    extra = {} if params is None else {"dexdata.debias_params": json.dumps(params, sort_keys=True)}
    return _schema("debias_conditions", CONDITION_FIELDS, extra)


CONDITIONS = conditions_schema()

COVERAGE = _schema("debias_coverage", [
    column("object_id", pa.string(), "", "object id"),
    column("num_points", pa.int32(), "", "points in the object's point cloud"),
    column("successes_before", pa.int64(), "", "successes of the object in the 'before' dataset"),
    column("successes_after", pa.int64(), "", "successes of the object in the 'after' dataset"),
    column("points_associated_before", pa.int32(), "", "points ever associated in the 'before' dataset"),
    column("points_associated_after", pa.int32(), "", "points ever associated in the 'after' dataset"),
    column("coverage_before", pa.float64(), "", "share of the object's points ever associated, before"),
    column("coverage_after", pa.float64(), "", "share of the object's points ever associated, after"),
])

ENTROPY = _schema("debias_entropy", [
    column("round", pa.int32(), "", "data-engine round (0 = the seed dataset)"),
    column("hand", pa.string(), "", "hand name"),
    column("num_grasps", pa.int64(), "", "grasps of the round's dataset"),
    column("h_mean", pa.float64(), "nats", "mean over actuated joints of the joint-value entropy, 10000 bins"),
    column("h_std", pa.float64(), "nats", "population std over joints of the entropy, 10000 bins"),
    column("h_mean_100", pa.float64(), "nats", "mean joint entropy with 100 bins"),
    column("h_std_100", pa.float64(), "nats", "std of the joint entropy with 100 bins"),
])

ALL = {
    "debias_associated": ASSOCIATED, "debias_point_counts": POINT_COUNTS, "debias_scenes": SCENES,
    "debias_conditions": CONDITIONS, "debias_coverage": COVERAGE, "debias_entropy": ENTROPY,
}


def params_of(schema: pa.Schema) -> dict[str, Any]:
    """The ``dexdata.debias_params`` stored in a conditions table's metadata ({} when absent)."""
    raw = (schema.metadata or {}).get(b"dexdata.debias_params")
    return {} if raw is None else json.loads(raw)


if __name__ == "__main__":
    for name, s in ALL.items():
        print(f"### `{name}`\n\n{markdown(s)}\n")
