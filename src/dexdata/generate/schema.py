"""Arrow schema of a round's dataset: one row per successful lift demonstration.

The grasp columns of :mod:`dexdata.grasp.schema` (the key pose, world frame; energies of the seed
optimisation or of the post-optimisation), then where the row came from, its trajectory as
planned (:mod:`dexdata.motion.schema`) and what the simulator measured (:mod:`dexdata.sim`).
Rows of round r-1 are carried into round r unchanged (``round`` says where each row was made), so
every round's dataset contains the previous one.

With cross-engine labels (config ``simulate.require``) the lift engine label columns of
:mod:`dexdata.sim.schema` follow (``engine_labels=True``): schema version 1.1; without them the
layout is 1.0's, unchanged.
"""

from __future__ import annotations

import json

import pyarrow as pa

from dexdata.grasp.schema import GRASP_FIELDS
from dexdata.sim.schema import ENGINE_FIELDS, ENGINE_LABELS_VERSION, LIFT_ENGINE_COLUMNS
from dexdata.tables import QUAT, column, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"
# generated grasps of round r get grasp_id = r * GRASP_ID_STRIDE + k, unique within their group
GRASP_ID_STRIDE = 1_000_000

SOURCE_FIELDS = [
    column("demo_id", pa.string(), "", "unique id: <hand>/<object>/<scale>/<pose>/<grasp_id>"),
    column("round", pa.int32(), "", "round that produced the row (0: seed optimisation)"),
    column("source", pa.string(), "", "seed | generated"),
    column("point_index", pa.int32(), "", "associated point of the key pose (row of the object's point cloud)"),
]


def outcome_fields() -> list[pa.Field]:
    return [
        column("key_frame", pa.int32(), "", "index of the frame that reaches the key pose"),
        column("base_quat_wxyz_world", QUAT, "", "base frame of the trajectory's root rotation joints"),
        column("control_hz", pa.float64(), "Hz", "control frequency of the frames"),
        column("lift_height_m", pa.float64(), "m", "object rise at the end of the rollout"),
        column("num_contact_fingers", pa.int32(), "", "distinct fingers touching the object in the final frame"),
    ]


def dataset_schema(hand: str, joint_names: list[str], frame_names: list[str], num_frames: int,
                   engine_labels: bool = False) -> pa.Schema:
    """The round dataset's schema; ``engine_labels``: with the lift engine label columns (1.1)."""
    frame = pa.list_(pa.float32(), len(frame_names))
    fields = GRASP_FIELDS + SOURCE_FIELDS + [
        column("frames", pa.list_(frame, num_frames), "m | rad",
           "joint targets per frame: root x, y, z (m), root a, b, c (rad, base frame), actuated joints"),
    ] + outcome_fields() + ([ENGINE_FIELDS[c] for c in LIFT_ENGINE_COLUMNS] if engine_labels else [])
    return pa.schema(fields, metadata={
        "dexdata.schema": "demonstrations",
        "dexdata.schema_version": ENGINE_LABELS_VERSION if engine_labels else SCHEMA_VERSION,
        "dexdata.joint_names": json.dumps({hand: joint_names}, sort_keys=True),
        "dexdata.frame_names": json.dumps({hand: frame_names}, sort_keys=True),
        "dexdata.task": "lift",
    })


def demo_ids(table_like: dict[str, list]) -> list[str]:
    return [f"{h}/{o}/{s:g}/{p}/{g}" for h, o, s, p, g in zip(
        table_like["hand"], table_like["object_id"], table_like["scale_m"], table_like["pose_id"],
        table_like["grasp_id"])]
