"""The simulate stage's result tables: lift and articulation labels as pyarrow tables.

:func:`results_table` / :func:`articulation_results_table` write one row per result
(:class:`dexdata.physics.types.LiftResult`, :class:`dexdata.physics.types.ArticulationResult`),
``trajectory_index`` first; :func:`lift_results_schema` / :func:`articulation_results_schema`
declare the columns (units in the names and in the field metadata). Docs: ``docs/simulate.md``.

Cross-engine labels (config ``simulate.require``, docs/simulate.md "Cross-engine labels"):
:func:`with_engine_labels` appends one list column per quantity, one entry per engine
(:data:`ENGINE_FIELDS`; the engine names in ``engines``), and makes ``success`` the AND of the
deciding engines; every other column stays the primary engine's. A table without them is the
schema version 1.0 layout, one with them 1.1.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import pyarrow as pa

from dexdata.physics.tasks import combined_success
from dexdata.physics.types import (
    ARTICULATION_FAILURE_REASONS,
    FAILURE_REASONS,
    ArticulationResult,
    LiftResult,
)
from dexdata.tables import VEC3, column

SCHEMA_VERSION = "1.0"  # the lift and articulation result tables without engine labels
ENGINE_LABELS_VERSION = "1.1"  # ... and with them (the 1.0 columns, then ENGINE_FIELDS)


# -- table ----------------------------------------------------------------------------------------
def _field(name, type_, unit, doc):
    """A non-null result column with its unit and description in the field metadata."""
    return pa.field(name, type_, nullable=False, metadata={"unit": unit, "doc": doc})


def _results_to_table(results, schema):
    """One row per result: ``trajectory_index`` then every other column read from the result's
    attribute of that name (numpy arrays become lists)."""
    cols: dict[str, list] = {name: [] for name in schema.names}
    for i, r in enumerate(results):
        cols["trajectory_index"].append(i)
        for name in schema.names[1:]:
            value = getattr(r, name)
            cols[name].append([float(v) for v in value] if isinstance(value, np.ndarray) else value)
    return pa.Table.from_pydict(cols, schema=schema)


def lift_results_schema():
    """The pyarrow schema of :func:`results_table` (units in the names and in the field metadata)."""
    f = _field

    return pa.schema([
        f("trajectory_index", pa.int32(), "", "position of the trajectory in the input list"),
        f("success", pa.bool_(), "", "lifted enough with enough fingers (failure_reason == 'ok')"),
        f("failure_reason", pa.string(), "", "one of " + ", ".join(FAILURE_REASONS)),
        f("lift_height_m", pa.float64(), "m", "object centre of mass height at the end minus at the start"),
        f("final_object_pos_world_m", pa.list_(pa.float64(), 3), "m", "object frame origin at the end, world"),
        f("final_object_quat_wxyz", pa.list_(pa.float64(), 4), "", "object orientation at the end, world"),
        f("contact_fingers", pa.list_(pa.string()), "", "distinct fingers touching the object in the final step"),
        f("num_contact_fingers", pa.int32(), "", "len(contact_fingers)"),
        f("contact_links", pa.list_(pa.string()), "", "every hand link touching the object in the final step"),
        f("touched_fingers", pa.list_(pa.string()), "", "finger links that touched the object at any step"),
        f("start_penetration_m", pa.float64(), "m", "deepest hand-object/table overlap at the first step"),
        f("key_frame_object_shift_m", pa.float64(), "m", "object centre of mass displacement at the key frame"),
        f("max_object_speed_m_s", pa.float64(), "m/s", "largest object speed seen at a control frame"),
        f("num_frames", pa.int32(), "", "trajectory control frames (without the hold)"),
        f("key_frame", pa.int32(), "", "the trajectory's key frame"),
        f("sim_seconds", pa.float64(), "s", "simulated time (stops early on penetration or instability)"),
        f("wall_seconds", pa.float64(), "s", "wall time of the rollout"),
        f("detail", pa.string(), "", "penetrating links or the instability, else empty"),
    ], metadata={"dexdata.schema": "lift_results", "dexdata.schema_version": SCHEMA_VERSION})


def results_table(results: Sequence[LiftResult]):
    """A pyarrow Table of lift results, one row per result (schema :func:`lift_results_schema`)."""
    return _results_to_table(results, lift_results_schema())


def articulation_results_schema():
    """The pyarrow schema of :func:`articulation_results_table` (units in the names and in the field
    metadata; joint quantities are in ``joint_unit``: rad for a revolute joint, m for a prismatic one)."""
    f = _field

    joint = "rad or m (joint_unit)"
    return pa.schema([
        f("trajectory_index", pa.int32(), "", "position of the trajectory in the input list"),
        f("success", pa.bool_(), "", "opened enough with enough fingers on the moving link (failure_reason == 'ok')"),
        f("failure_reason", pa.string(), "", "one of " + ", ".join(ARTICULATION_FAILURE_REASONS)),
        f("object_name", pa.string(), "", "the articulated object's name (default: its folder's name)"),
        f("moving_link", pa.string(), "", "the interactable (moving) link"),
        f("joint_name", pa.string(), "", "the interactable joint"),
        f("joint_type", pa.string(), "", "revolute or prismatic"),
        f("joint_unit", pa.string(), "", "rad (revolute) or m (prismatic): the unit of the joint columns"),
        f("opening", pa.float64(), joint, "joint value at the end minus at the start, times the opening sign"),
        f("opening_max", pa.float64(), joint, "largest opening seen at a control frame"),
        f("required_opening", pa.float64(), joint, "the opening success needs (required_opening)"),
        f("start_joint_value", pa.float64(), joint, "interactable joint value at the start"),
        f("final_joint_value", pa.float64(), joint, "interactable joint value at the end of the hold"),
        f("key_frame_opening", pa.float64(), joint, "opening at the end of the key frame (NaN if not reached)"),
        f("joint_values", pa.list_(pa.float64()), joint, "joint value at the start and after every control frame run"),
        f("contact_fingers", pa.list_(pa.string()), "", "distinct fingers touching the moving link in the final step"),
        f("num_contact_fingers", pa.int32(), "", "len(contact_fingers)"),
        f("contact_links", pa.list_(pa.string()), "", "every hand link touching the moving link in the final step"),
        f("touched_fingers", pa.list_(pa.string()), "", "finger links that touched the moving link at any step"),
        f("touched_other_links", pa.list_(pa.string()), "", "hand links that touched another object link at any step"),
        f("start_penetration_m", pa.float64(), "m", "deepest hand-object/table overlap at the first step"),
        f("max_link_speed_m_s", pa.float64(), "m/s", "largest object link speed seen at a control frame"),
        f("num_frames", pa.int32(), "", "trajectory control frames (without the hold)"),
        f("key_frame", pa.int32(), "", "the trajectory's key frame"),
        f("sim_seconds", pa.float64(), "s", "simulated time (stops early on penetration or instability)"),
        f("wall_seconds", pa.float64(), "s", "wall time of the rollout"),
        f("detail", pa.string(), "", "penetrating links or the instability, else empty"),
    ], metadata={"dexdata.schema": "articulation_results", "dexdata.schema_version": SCHEMA_VERSION})


def articulation_results_table(results: Sequence[ArticulationResult]):
    """A pyarrow Table of articulation results, one row per result (schema
    :func:`articulation_results_schema`)."""
    return _results_to_table(results, articulation_results_schema())


# -- cross-engine labels (simulate.require) -------------------------------------------------------
_PER_ENGINE = "one entry per engine, in the order of engines"
ENGINE_FIELDS = {f.name: f for f in [
    column("engines", pa.list_(pa.string()), "", "the engines that labelled the row: simulate.backend (the "
           "primary, whose verdict every other column holds) first, then simulate.require's others"),
    column("engine_success", pa.list_(pa.bool_()), "", f"each engine's verdict ({_PER_ENGINE})"),
    column("engine_failure_reason", pa.list_(pa.string()), "", f"each engine's failure reason ({_PER_ENGINE})"),
    column("engine_object_displacement_world_m", pa.list_(VEC3), "m",
           f"object centre of mass at the end minus at the start, world frame ({_PER_ENGINE}; lift; NaN for "
           f"articulation)"),
    column("engine_object_displacement_m", pa.list_(pa.float64()), "m",
           f"norm of engine_object_displacement_world_m ({_PER_ENGINE}; lift; NaN for articulation)"),
    column("engine_lift_height_m", pa.list_(pa.float64()), "m",
           f"z of engine_object_displacement_world_m: the object's rise ({_PER_ENGINE}; lift; NaN for articulation)"),
    column("engine_opening", pa.list_(pa.float64()), "rad or m (joint_unit)",
           f"the interactable joint's opening at the end ({_PER_ENGINE}; articulation; NaN for lift)"),
]}
LIFT_ENGINE_COLUMNS = ("engines", "engine_success", "engine_failure_reason", "engine_object_displacement_world_m",
                       "engine_object_displacement_m", "engine_lift_height_m")
ARTICULATION_ENGINE_COLUMNS = ("engines", "engine_success", "engine_failure_reason", "engine_opening")
ENGINE_COLUMNS = tuple(ENGINE_FIELDS)  # both tasks' (the release's), in this order
COMBINED_SUCCESS_DOC = ("every engine of simulate.require says success (engine_success); failure_reason and the "
                        "other columns are the primary engine's (simulate.backend)")


def engine_columns(task: str) -> tuple[str, ...]:
    """The engine label columns of a ``lift`` or ``articulation`` result table."""
    if task not in ("lift", "articulation"):
        raise ValueError(f"task {task!r} is not 'lift' or 'articulation'")
    return LIFT_ENGINE_COLUMNS if task == "lift" else ARTICULATION_ENGINE_COLUMNS


def _displacement(r: LiftResult) -> list[float]:
    d = r.object_displacement_world_m
    return [float("nan")] * 3 if d is None else [float(v) for v in np.asarray(d, np.float64).reshape(3)]


def engine_label_values(task: str, results_by_engine: Mapping[str, Sequence]) -> dict[str, list]:
    """The engine columns of :func:`engine_columns` as Python lists, one row per trajectory:
    ``results_by_engine`` is engine -> results (:class:`LiftResult` or :class:`ArticulationResult`),
    the primary engine first, every engine's results in the same trajectory order."""
    engines = list(results_by_engine)
    counts = {len(v) for v in results_by_engine.values()}
    if len(counts) > 1:
        raise ValueError(f"engines labelled different numbers of trajectories: "
                         f"{ {e: len(v) for e, v in results_by_engine.items()} }")
    n = counts.pop() if counts else 0
    per = [[results_by_engine[e][i] for e in engines] for i in range(n)]
    cols: dict[str, list] = {"engines": [list(engines) for _ in range(n)],
                             "engine_success": [[bool(r.success) for r in rs] for rs in per],
                             "engine_failure_reason": [[r.failure_reason for r in rs] for rs in per]}
    if task == "lift":
        disp = [[_displacement(r) for r in rs] for rs in per]
        cols["engine_object_displacement_world_m"] = disp
        cols["engine_object_displacement_m"] = [[float(np.linalg.norm(d)) for d in ds] for ds in disp]
        cols["engine_lift_height_m"] = [[d[2] for d in ds] for ds in disp]
    else:
        cols["engine_opening"] = [[float(r.opening) for r in rs] for rs in per]
    return {c: cols[c] for c in engine_columns(task)}


def with_engine_labels(results: pa.Table, task: str, results_by_engine: Mapping[str, Sequence],
                       deciding: Sequence[str]) -> pa.Table:
    """The primary engine's result table (:func:`results_table` or :func:`articulation_results_table`
    of the first engine's results) with ``success`` the AND of the ``deciding`` engines
    (:func:`dexdata.physics.deciding_engines`), its field doc saying so, and the engine columns
    appended; schema version :data:`ENGINE_LABELS_VERSION`."""
    values = engine_label_values(task, results_by_engine)
    if results.num_rows != len(values["engines"]):
        raise ValueError(f"{results.num_rows} result rows but {len(values['engines'])} labelled trajectories")
    success = combined_success({e: [r.success for r in rs] for e, rs in results_by_engine.items()}, deciding)
    i = results.schema.get_field_index("success")
    field = results.schema.field(i).with_metadata({"unit": "", "doc": COMBINED_SUCCESS_DOC})
    out = results.set_column(i, field, pa.array(success, pa.bool_()))
    for name, vals in values.items():
        out = out.append_column(ENGINE_FIELDS[name], pa.array(vals, ENGINE_FIELDS[name].type))
    meta = dict(out.schema.metadata or {})
    meta[b"dexdata.schema_version"] = ENGINE_LABELS_VERSION.encode()
    return out.replace_schema_metadata(meta)
