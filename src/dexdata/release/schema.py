"""Columns of a release's demonstration files ``data/<task>/<hand>/part-NNNNN.parquet``.

One row per demonstration that the simulator accepted. The DoFs follow :mod:`dexdata.motion.schema`
(root x, y, z in m, root a, b, c in rad about the trajectory's base frame, then the actuated joints;
names in the file metadata ``dexdata.frame_names``); the key pose is in the world frame of the
scene (table top z = 0; an articulated object's base at the origin).

Format 2.x stores the trajectory joint-major, ``trajectory_by_dof`` (N_DOF series of N_frames
values, in the order of ``dexdata.frame_names``): each DoF's slowly changing values are
neighbours, which zstd compresses to 2.9 kB per 64-frame Shadow demonstration against 3.7 kB
frame-major (docs/release.md#storage). Format 1.x stored it frame-major as ``trajectory``
(N_frames x N_DOF); the renamed column makes a 1.x reader fail on a missing column instead of
reading transposed values. Read trajectories through :func:`trajectory_frames`, which returns
``(rows, N_frames, N_DOF)`` from either.

With cross-engine labels (config ``simulate.require``) every row also holds each engine's verdict
and object displacement (:data:`ENGINE_FIELDS`, from :mod:`dexdata.sim.schema`; one list entry per
engine, the primary first): format version 2.1. Without them the files are format 2.0.

Storage (:func:`write_options`, docs/release.md#storage): every vector is a fixed-size list (one
hand's widths); floats are BYTE_STREAM_SPLIT without a dictionary, the sorted ``demo_id`` is
DELTA_BYTE_ARRAY, the low-cardinality columns are dictionary-encoded; zstd; page checksums. All
lossless: the values read back are bit-identical to the ones written.
"""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pyarrow as pa

from dexdata.errors import ReleaseError
from dexdata.sim.schema import ENGINE_COLUMNS
from dexdata.sim.schema import ENGINE_FIELDS as _SIM_ENGINE_FIELDS
from dexdata.tables import QUAT, VEC3, column

FORMAT_VERSION = "2.0"  # the release without engine labels
ENGINE_LABELS_FORMAT_VERSION = "2.1"  # 2.0's columns, then ENGINE_FIELDS (simulate.require)
# major -> the newest minor this code reads in full (check_format_version): 1.x frame-major, 2.x joint-major
READ_FORMATS = {1: 1, 2: 1}
READ_MAJOR, READ_MINOR = max(READ_FORMATS), READ_FORMATS[max(READ_FORMATS)]  # the newest format: the one written

TRAJECTORY = "trajectory_by_dof"  # format 2.x: N_DOF x N_frames (joint-major)
FRAME_MAJOR_TRAJECTORY = "trajectory"  # format 1.x: N_frames x N_DOF
TRAJECTORY_COLUMNS = {1: FRAME_MAJOR_TRAJECTORY, 2: TRAJECTORY}  # format major -> its trajectory column

log = logging.getLogger(__name__)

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


KEY_JOINTS = [f.name for f in BASE_FIELDS].index("key_joint_pos_rad")

# every engine's label and displacement, both tasks' quantities (NaN where one does not apply)
ENGINE_FIELDS = [_SIM_ENGINE_FIELDS[c] for c in ENGINE_COLUMNS]


def format_version(engine_labels: bool) -> str:
    """The release format of files with (1.1) or without (1.0) the engine label columns."""
    return ENGINE_LABELS_FORMAT_VERSION if engine_labels else FORMAT_VERSION


def check_format_version(version: object, where: str) -> tuple[int, int]:
    """LeRobot's ``check_version_compatibility`` for a release's ``format_version`` (``where``: the
    file it comes from). This code reads the majors of :data:`READ_FORMATS` (1.x frame-major, 2.x
    joint-major); another major version is an error: a newer one asks for a newer dexdata, an older
    one predates what this code reads; a newer minor version of a major it reads (columns added at
    the end) is read with a warning. Returns ``(major, minor)``."""
    m = re.fullmatch(r"(\d+)\.(\d+)", str(version))
    if m is None:
        raise ReleaseError(f"{where}: format_version {version!r} is not MAJOR.MINOR")
    major, minor = int(m.group(1)), int(m.group(2))
    reads = ", ".join(f"{k}.x" for k in sorted(READ_FORMATS))
    if major > READ_MAJOR:
        raise ReleaseError(f"{where}: release format {version} is newer than this dexdata reads "
                           f"({reads}, up to {READ_MAJOR}.{READ_MINOR}): upgrade dexdata to read it")
    if major not in READ_FORMATS:
        raise ReleaseError(f"{where}: release format {version} is older than this dexdata reads "
                           f"({reads}): read it with the dexdata version that wrote it")
    if minor > READ_FORMATS[major]:
        log.warning("%s: release format %s is newer than this dexdata knows (%d.%d): columns it does not know "
                    "are read as they are", where, version, major, READ_FORMATS[major])
    return major, minor


def release_schema(hand: str, joint_names: list[str], frame_names: list[str], num_frames: int,
                   engine_labels: bool = False) -> pa.Schema:
    """One task and hand's data file schema; ``engine_labels``: with :data:`ENGINE_FIELDS` last.
    ``key_joint_pos_rad`` is a fixed-size list of the hand's ``len(joint_names)`` joints (like the
    trajectory's frames), not :data:`BASE_FIELDS`' variable-size list of the hand-neutral contract."""
    series = pa.list_(pa.float32(), num_frames)
    key_joints = BASE_FIELDS[KEY_JOINTS]
    fields = BASE_FIELDS[:11] + [
        column(TRAJECTORY, pa.list_(series, len(frame_names)), "m | rad",
               "N_DOF x N_frames joint targets, one series per DoF (root x, y, z, a, b, c, then the actuated "
               "joints; names dexdata.frame_names); frames (N_frames x N_DOF) via "
               "dexdata.release.schema.trajectory_frames"),
    ] + BASE_FIELDS[11:KEY_JOINTS] + [
        key_joints.with_type(pa.list_(pa.float32(), len(joint_names))),
    ] + BASE_FIELDS[KEY_JOINTS + 1:] + (ENGINE_FIELDS if engine_labels else [])
    return pa.schema(fields, metadata={
        "dexdata.schema": "release", "dexdata.format_version": format_version(engine_labels),
        "dexdata.joint_names": json.dumps({hand: joint_names}, sort_keys=True),
        "dexdata.frame_names": json.dumps({hand: frame_names}, sort_keys=True),
    })


def _nested_shape(t: pa.DataType) -> tuple[int, int] | None:
    """``(outer, inner)`` widths of a ``fixed_size_list<fixed_size_list<float32>>`` type, else None."""
    if (pa.types.is_fixed_size_list(t) and pa.types.is_fixed_size_list(t.value_type)
            and pa.types.is_float32(t.value_type.value_type)):
        return t.list_size, t.value_type.list_size
    return None


def trajectory_layout(schema: pa.Schema, where: str) -> tuple[str, int, int]:
    """``(column, N_frames, N_DOF)`` of release rows of either format: ``trajectory_by_dof``
    (2.x, N_DOF x N_frames) or ``trajectory`` (1.x, N_frames x N_DOF), each nested fixed-size
    float32 lists. A ReleaseError naming ``where`` when neither column (or both) is there or its
    type is another."""
    present = [c for c in (TRAJECTORY, FRAME_MAJOR_TRAJECTORY) if c in schema.names]
    if len(present) != 1:
        raise ReleaseError(f"{where}: release rows need one trajectory column ({TRAJECTORY}, format 2.x, or "
                           f"{FRAME_MAJOR_TRAJECTORY}, format 1.x); columns {schema.names}")
    name = present[0]
    shape = _nested_shape(schema.field(name).type)
    if shape is None:
        layout = "N_DOF x N_frames" if name == TRAJECTORY else "N_frames x N_DOF"
        raise ReleaseError(f"{where}: {name} is {schema.field(name).type}, not {layout} float32 fixed-size lists")
    return (name, shape[1], shape[0]) if name == TRAJECTORY else (name, shape[0], shape[1])


def trajectory_frames(data) -> np.ndarray:
    """The trajectories of release rows as one ``(rows, N_frames, N_DOF)`` float32 array (C-ordered),
    whatever the file layout (``trajectory_by_dof`` of format 2.x is transposed, ``trajectory`` of
    1.x read as it is; the values bit for bit): ``data`` is a pyarrow Table, RecordBatch or dataset
    of one hand's rows, or one row as a mapping (``to_pylist()``, a pandas row), then
    ``(N_frames, N_DOF)``. Read trajectories through this, not the column, so code keeps working
    across format versions."""
    if isinstance(data, dict) or hasattr(data, "keys") and not hasattr(data, "schema"):
        keys = list(data.keys())
        present = [c for c in (TRAJECTORY, FRAME_MAJOR_TRAJECTORY) if c in keys]
        if len(present) != 1:
            raise ReleaseError(f"a release row needs one trajectory column ({TRAJECTORY} or "
                               f"{FRAME_MAJOR_TRAJECTORY}); columns {sorted(keys)}")
        values = np.stack([np.asarray(v, np.float32) for v in data[present[0]]])
        return np.ascontiguousarray(values.T) if present[0] == TRAJECTORY else values
    if hasattr(data, "to_table") and not isinstance(data, (pa.Table, pa.RecordBatch)):
        name, _, _ = trajectory_layout(data.schema, "release dataset")
        data = data.to_table(columns=[name])
    name, num_frames, num_dof = trajectory_layout(data.schema, "release rows")
    col = data.column(name)
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    if col.null_count:
        raise ReleaseError(f"release rows: {col.null_count} rows without a {name} value (null)")
    flat = col.flatten().flatten().to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    if name == FRAME_MAJOR_TRAJECTORY:
        return flat.reshape(len(col), num_frames, num_dof)
    return np.ascontiguousarray(flat.reshape(len(col), num_dof, num_frames).transpose(0, 2, 1))


def by_dof(frames: pa.ChunkedArray | pa.Array, where: str) -> pa.ChunkedArray:
    """The write side: frame-major trajectories (``fixed_size_list<fixed_size_list<float32, N_DOF>,
    N_frames>``, the planner's ``frames``) as the release's ``trajectory_by_dof`` column (N_DOF series
    of N_frames), chunk by chunk (memory: one chunk's copy), values bit for bit. ``where``: the file
    the column comes from, named when it is not such a column or holds a null."""
    chunks = frames.chunks if isinstance(frames, pa.ChunkedArray) else [frames]
    shape = _nested_shape(frames.type)
    if shape is None:
        raise ReleaseError(f"{where}: frames is {frames.type}, not N_frames x N_DOF float32 fixed-size lists")
    num_frames, num_dof = shape
    out_type = pa.list_(pa.list_(pa.float32(), num_frames), num_dof)
    out = []
    for chunk in chunks:
        if chunk.null_count:
            raise ReleaseError(f"{where}: {chunk.null_count} rows without frames (null)")
        flat = chunk.flatten().flatten().to_numpy(zero_copy_only=False)
        series = np.ascontiguousarray(flat.reshape(len(chunk), num_frames, num_dof).transpose(0, 2, 1))
        out.append(pa.FixedSizeListArray.from_arrays(
            pa.FixedSizeListArray.from_arrays(pa.array(series.reshape(-1), pa.float32()), num_frames), num_dof))
    return pa.chunked_array(out, out_type)


# --- storage: how the data files are encoded (lossless; docs/release.md#storage) ---

ZSTD_LEVEL = 3  # measured: level 9 0.6% smaller at 2.7x the write time, 19 1.5% smaller at 20x
# few distinct values per file: dictionary-encoded (RLE indices); every other column is not
DICTIONARY_COLUMNS = ("task", "hand", "object_id", "object_scale_m", "pose_id", "articulation_joint", "split",
                      "round", "source", "key_frame", "control_hz", "num_contact_fingers", "engines",
                      "engine_success", "engine_failure_reason")
# sorted unique ids share long prefixes: each value stores only what differs from the previous one
DELTA_BYTE_ARRAY_COLUMNS = ("demo_id",)


def leaf_paths(field: pa.Field) -> list[tuple[str, pa.DataType]]:
    """The Parquet leaf columns of an Arrow field (``name.list.element...``) and their value types:
    the names pyarrow's per-column writer options match (a top-level name of a list is ignored)."""
    path, t = field.name, field.type
    while pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t):
        path, t = f"{path}.list.element", t.value_type
    return [(path, t)]


def column_encodings(schema: pa.Schema) -> dict[str, str]:
    """Leaf column -> Parquet encoding, for the columns that are not dictionary-encoded: floating
    point BYTE_STREAM_SPLIT (the bytes of each value split into streams, so zstd sees the slowly
    changing sign/exponent bytes together), sorted ids DELTA_BYTE_ARRAY, the rest PLAIN."""
    out = {}
    for f in schema:
        if f.name in DICTIONARY_COLUMNS:
            continue
        for path, t in leaf_paths(f):
            out[path] = ("BYTE_STREAM_SPLIT" if pa.types.is_floating(t) else
                         "DELTA_BYTE_ARRAY" if f.name in DELTA_BYTE_ARRAY_COLUMNS else "PLAIN")
    return out


def write_options(schema: pa.Schema) -> dict:
    """``pyarrow.parquet.write_table`` keyword arguments of a release data file (module doc)."""
    return {"compression": "zstd", "compression_level": ZSTD_LEVEL,
            "use_dictionary": [p for f in schema if f.name in DICTIONARY_COLUMNS for p, _ in leaf_paths(f)],
            "column_encoding": column_encodings(schema), "write_page_checksum": True,
            "write_statistics": True}
