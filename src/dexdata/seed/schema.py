"""Arrow schemas of the seed stage's outputs.

- ``seed/<hand>/shard-NNNN.parquet``: the grasp table (:mod:`dexdata.grasp.schema`, the contract
  every grasp stage shares) with the metric columns of :mod:`dexdata.metrics.grasps`:
  :func:`seed_schema`;
- ``articulation/seed/<hand>.parquet``: key poses on articulated objects: :func:`articulation_schema`.
"""

from __future__ import annotations

import json

import pyarrow as pa

from dexdata.grasp.schema import GRASP_FIELDS, grasp_schema
from dexdata.metrics.grasps import METRIC_FIELDS
from dexdata.tables import column


def seed_schema(joint_names: dict[str, list[str]]) -> pa.Schema:
    """A seed shard's table: the grasp columns, then the metric columns."""
    return grasp_schema(joint_names, METRIC_FIELDS)


def articulation_schema(joint_names: dict[str, list[str]]) -> pa.Schema:
    """Key poses of the articulation task (``articulation/seed/<hand>.parquet``); the pose, contact
    and energy columns are the grasp table's (:mod:`dexdata.grasp.schema`)."""

    shared = {f.name: f for f in GRASP_FIELDS}
    fields = [
        column("object_id", pa.string(), "", "articulated object id (assets/articulated/<id>)"),
        column("family", pa.string(), "", "generator family or the PartNet source"),
        shared["hand"],
        column("grasp_id", pa.int64(), "", "index of the key pose among the object's starts"),
        column("joint_type", pa.string(), "", "revolute | prismatic: the interactable joint"),
        column("joint_value", pa.float64(), "rad | m", "the interactable joint's value in the key pose (closed)"),
        *(shared[n] for n in ("root_pos_world_m", "root_quat_wxyz_world", "joint_pos_rad", "contact_ids")),
        column("e_tws", pa.float64(), "", "task wrench space energy (0 best, 2 worst)"),
        *(shared[n] for n in ("e_dis", "e_sdf", "e_self", "e_joint", "energy")),
    ]
    return pa.schema(fields, metadata={"dexdata.schema": "articulation_grasps", "dexdata.schema_version": "1.0",
                                       "dexdata.joint_names": json.dumps(joint_names, sort_keys=True)})
