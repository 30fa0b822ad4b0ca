"""The simulate stage's result tables: lift and articulation labels as pyarrow tables.

:func:`results_table` / :func:`articulation_results_table` write one row per result
(:class:`dexdata.physics.types.LiftResult`, :class:`dexdata.physics.types.ArticulationResult`),
``trajectory_index`` first; :func:`lift_results_schema` / :func:`articulation_results_schema`
declare the columns (units in the names and in the field metadata). Docs: ``docs/simulate.md``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pyarrow as pa

from dexdata.physics.types import (
    ARTICULATION_FAILURE_REASONS,
    FAILURE_REASONS,
    ArticulationResult,
    LiftResult,
)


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
    ], metadata={"dexdata.schema": "lift_results", "dexdata.schema_version": "1.0"})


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
    ], metadata={"dexdata.schema": "articulation_results", "dexdata.schema_version": "1.0"})


def articulation_results_table(results: Sequence[ArticulationResult]):
    """A pyarrow Table of articulation results, one row per result (schema
    :func:`articulation_results_schema`)."""
    return _results_to_table(results, articulation_results_schema())
