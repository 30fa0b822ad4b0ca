"""Arrow schema of trajectory tables (``trajectories/<hand>/<shard>.parquet``).

One row per demonstration: the seed grasp it was planned from (its key columns), the task, and the
whole trajectory as ``frames``: a fixed-size list of ``num_frames`` frames, each a fixed-size list
of ``6 + A`` float32 drive targets of the floating hand (names in the table metadata
``dexdata.frame_names``, a JSON object hand -> names: root x/y/z [m], root rx/ry/rz [rad, intrinsic
x-y-z], then the actuated joints). Frames are ``1 / control_hz`` seconds apart. Root targets are in
the base frame ``base_quat_wxyz_world`` (world pose of the root = base rotation times the frame's
root pose): the simulator places the hand's fixed base link there.
"""

from __future__ import annotations

import json

import pyarrow as pa

from dexdata.tables import QUAT, VEC3, column, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"

KEY_FIELDS = [
    column("object_id", pa.string(), "", "object id (assets/objects.parquet)"),
    column("scale_m", pa.float64(), "m", "object scale"),
    column("pose_id", pa.int32(), "", "stable pose on the table; -1 in free space"),
    column("hand", pa.string(), "", "hand name"),
    column("grasp_id", pa.int64(), "", "the seed grasp's grasp_id within its (object, scale, pose, hand) group"),
    column("task", pa.string(), "", "lift | articulation"),
    column("object_pos_world_m", VEC3, "m", "object origin at the start, world frame (table top z = 0)"),
    column("object_quat_wxyz_world", QUAT, "", "object orientation at the start, world frame"),
]


def trajectory_fields(num_frames: int, width: int) -> list[pa.Field]:
    frame = pa.list_(pa.float32(), width)
    return KEY_FIELDS + [
        column("frames", pa.list_(frame, num_frames), "m | rad",
           "drive targets per control frame: root x, y, z, rx, ry, rz, then actuated joints"),
        column("key_frame", pa.int32(), "", "index of the frame that reaches the key pose (grasp)"),
        column("base_quat_wxyz_world", QUAT, "",
           "orientation of the floating hand's base frame (at the world origin) the root targets are in"),
        column("control_hz", pa.float64(), "Hz", "control frequency of the frames"),
        column("pregrasp_clear", pa.bool_(), "", "the pre-grasp (opened, backed-off) pose touches neither object nor table"),
        column("max_reach_penetration_m", pa.float64(), "m",
           "worst summed sphere penetration (E_sdf) of a reach frame into object and table"),
    ]


def trajectory_schema(frame_names: dict[str, list[str]], num_frames: int) -> pa.Schema:
    widths = {len(v) for v in frame_names.values()}
    if len(widths) != 1:
        raise ValueError(f"trajectory table: one hand per table (frame widths {sorted(widths)})")
    return pa.schema(trajectory_fields(num_frames, widths.pop()), metadata={
        "dexdata.schema": "trajectories", "dexdata.schema_version": SCHEMA_VERSION,
        "dexdata.frame_names": json.dumps(frame_names, sort_keys=True),
    })


def frame_names_of(schema: pa.Schema) -> dict[str, list[str]]:
    raw = (schema.metadata or {}).get(b"dexdata.frame_names")
    if raw is None:
        raise ValueError("not a dexdata trajectory table: no dexdata.frame_names metadata")
    return json.loads(raw)
