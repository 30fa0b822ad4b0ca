"""Arrow schema of grasp tables (the seed stage's output; any stage that writes grasps).

Frames: ``_world`` is the scene frame. In table-top scenes it is the table frame (z up, table top
at z = 0) with the object resting in stable pose ``pose_id``; in free space it is the object frame
(``pose_id`` = -1, object pose identity). The hand pose is the pose of the hand's root link.
Joint values are the hand's actuated joints, in the order of the table metadata
``dexdata.joint_names`` (a JSON object: hand -> list of names).
"""

from __future__ import annotations

import json

import pyarrow as pa

from dexdata.tables import QUAT, VEC3, column, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"

GRASP_FIELDS = [
    column("object_id", pa.string(), "", "object id (assets/objects.parquet)"),
    column("scale_m", pa.float64(), "m", "object scale"),
    column("pose_id", pa.int32(), "", "stable pose on the table (assets/stable_poses.parquet); -1 in free space"),
    column("scene", pa.string(), "", "table | free"),
    column("hand", pa.string(), "", "hand name"),
    column("grasp_id", pa.int64(), "", "index of the grasp within its (object, scale, pose, hand) group"),
    column("object_pos_world_m", VEC3, "m", "object origin in the world frame"),
    column("object_quat_wxyz_world", QUAT, "", "object orientation in the world frame"),
    column("root_pos_world_m", VEC3, "m", "hand root link position in the world frame"),
    column("root_quat_wxyz_world", QUAT, "", "hand root link orientation in the world frame (unit, w >= 0)"),
    column("joint_pos_rad", pa.list_(pa.float32()), "rad", "actuated joint values, names in the metadata"),
    column("contact_ids", pa.list_(pa.int32()), "", "indices of the chosen contact candidates (hand contacts table)"),
    column("e_fc", pa.float64(), "", "force-closure energy ||G c||"),
    column("e_dis", pa.float64(), "m", "sum of contact-to-surface distances"),
    column("e_sdf", pa.float64(), "m", "sphere penetration into object and scene meshes"),
    column("e_self", pa.float64(), "m", "self-penetration between spheres of non-adjacent links"),
    column("e_joint", pa.float64(), "rad", "joint-limit violation"),
    column("energy", pa.float64(), "", "weighted total energy"),
]


def grasp_schema(joint_names: dict[str, list[str]], extra: list[pa.Field] | None = None) -> pa.Schema:
    """The grasp schema with the joint names of every hand in the table, plus any extra columns."""
    return pa.schema(GRASP_FIELDS + list(extra or []), metadata={
        "dexdata.schema": "grasps", "dexdata.schema_version": SCHEMA_VERSION,
        "dexdata.joint_names": json.dumps(joint_names, sort_keys=True),
    })


def joint_names_of(schema: pa.Schema) -> dict[str, list[str]]:
    """The hand -> joint names map stored in a grasp table's metadata."""
    meta = schema.metadata or {}
    raw = meta.get(b"dexdata.joint_names")
    if raw is None:
        raise ValueError("not a dexdata grasp table: no dexdata.joint_names metadata")
    return json.loads(raw)
