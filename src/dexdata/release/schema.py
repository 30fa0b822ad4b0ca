"""Columns of a release's demonstration files ``data/<task>/<hand>/part-NNNNN.parquet``.

One row per demonstration that the simulator accepted. Frames follow :mod:`dexdata.motion.schema`
(root x, y, z in m, root a, b, c in rad about the trajectory's base frame, then the actuated joints;
names in the file metadata ``dexdata.frame_names``); the key pose is in the world frame of the
scene (table top z = 0; an articulated object's base at the origin).

With cross-engine labels (config ``simulate.require``) every row also holds each engine's verdict
and object displacement (:data:`ENGINE_FIELDS`, from :mod:`dexdata.sim.schema`; one list entry per
engine, the primary first): format version 1.1. Without them the files are format 1.0, unchanged.
"""

from __future__ import annotations

import json

import pyarrow as pa

from dexdata.sim.schema import ENGINE_COLUMNS
from dexdata.sim.schema import ENGINE_FIELDS as _SIM_ENGINE_FIELDS
from dexdata.tables import QUAT, VEC3, column

FORMAT_VERSION = "1.0"  # the release without engine labels
ENGINE_LABELS_FORMAT_VERSION = "1.1"  # 1.0's columns, then ENGINE_FIELDS (simulate.require)

BASE_FIELDS = [
    column("demo_id", pa.string(), "", "unique id: <task>/<hand>/<object>/<scale>/<pose>/<grasp_id>"),
    column("task", pa.string(), "", "lift | articulation"),
    column("hand", pa.string(), "", "hand name"),
    column("object_id", pa.string(), "", "object id (rigid: assets/objects.parquet; articulated: assets/articulated/<id>)"),
    column("object_scale_m", pa.float64(), "m", "object scale (1.0 for articulated objects, modelled in metres)"),
    column("pose_id", pa.int32(), "", "stable pose on the table (lift); -1 for articulated objects"),
    column("articulation_joint", pa.string(), "", "the interactable joint (articulation); empty for lift"),
    column("split", pa.string(), "", "train | test, decided from the object id alone"),
    column("round", pa.int32(), "", "engine round that produced the row (0: seed optimisation)"),
    column("source", pa.string(), "", "seed | generated"),
    column("key_frame", pa.int32(), "", "frame index of the key pose (the grasp)"),
    column("control_hz", pa.float64(), "Hz", "frame rate of the trajectory"),
    column("base_quat_wxyz_world", QUAT, "", "base frame of the root rotation joints"),
    column("object_pos_world_m", VEC3, "m", "object origin at the start"),
    column("object_quat_wxyz_world", QUAT, "", "object orientation at the start"),
    column("key_root_pos_world_m", VEC3, "m", "key pose: hand root position"),
    column("key_root_quat_wxyz_world", QUAT, "", "key pose: hand root orientation"),
    column("key_joint_pos_rad", pa.list_(pa.float32()), "rad", "key pose: actuated joints (names: dexdata.joint_names)"),
    column("e_task", pa.float64(), "", "task energy of the key pose: E_fc (lift) or E_tws (articulation)"),
    column("e_dis", pa.float64(), "m", "contact distance energy"),
    column("e_sdf", pa.float64(), "m", "sphere penetration energy"),
    column("e_self", pa.float64(), "m", "self-penetration energy"),
    column("e_joint", pa.float64(), "rad", "joint-limit energy"),
    column("lift_height_m", pa.float64(), "m", "object rise at the end (lift; NaN for articulation)"),
    column("opening", pa.float64(), "rad | m", "joint opening at the end (articulation; NaN for lift)"),
    column("num_contact_fingers", pa.int32(), "", "fingers touching the object in the final frame"),
]


# every engine's label and displacement, both tasks' quantities (NaN where one does not apply)
ENGINE_FIELDS = [_SIM_ENGINE_FIELDS[c] for c in ENGINE_COLUMNS]


def format_version(engine_labels: bool) -> str:
    """The release format of files with (1.1) or without (1.0) the engine label columns."""
    return ENGINE_LABELS_FORMAT_VERSION if engine_labels else FORMAT_VERSION


def release_schema(hand: str, joint_names: list[str], frame_names: list[str], num_frames: int,
                   engine_labels: bool = False) -> pa.Schema:
    """One task and hand's data file schema; ``engine_labels``: with :data:`ENGINE_FIELDS` last."""
    frame = pa.list_(pa.float32(), len(frame_names))
    fields = BASE_FIELDS[:11] + [
        column("trajectory", pa.list_(frame, num_frames), "m | rad",
           "N_frames x N_DOF joint targets: root x, y, z, a, b, c, then the actuated joints"),
    ] + BASE_FIELDS[11:] + (ENGINE_FIELDS if engine_labels else [])
    return pa.schema(fields, metadata={
        "dexdata.schema": "release", "dexdata.format_version": format_version(engine_labels),
        "dexdata.joint_names": json.dumps({hand: joint_names}, sort_keys=True),
        "dexdata.frame_names": json.dumps({hand: frame_names}, sort_keys=True),
    })
