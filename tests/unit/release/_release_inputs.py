"""Inputs of the release tests: small real round datasets, the objects index, a generate summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.generate import schema as gen_schema
from dexdata.release.stage import build_release

HANDS = {"inspire": ["j1", "j2"], "ability": ["a1", "a2", "a3"]}
OBJECTS = {"proc-box-0000": "train", "proc-cyl-0001": "test"}
NUM_FRAMES = 5


def _round_dataset(path: Path, hand: str, joints: list[str], rows: int, seed: int,
                   engine_labels: bool = False) -> pa.Table:
    rng = np.random.default_rng(seed)
    frames = ["x", "y", "z", "a", "b", "c", *joints]
    schema = gen_schema.dataset_schema(hand, joints, frames, NUM_FRAMES, engine_labels)
    objects = sorted(OBJECTS)
    cols = {
        "object_id": [objects[i % 2] for i in range(rows)], "scale_m": [0.08] * rows,
        "pose_id": [i % 3 for i in range(rows)], "scene": ["table"] * rows, "hand": [hand] * rows,
        "grasp_id": [i if i < rows // 2 else gen_schema.GRASP_ID_STRIDE + i for i in range(rows)],
        "object_pos_world_m": rng.normal(size=(rows, 3)).tolist(),
        "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "root_pos_world_m": rng.normal(size=(rows, 3)).tolist(),
        "root_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "joint_pos_rad": rng.uniform(0, 1, (rows, len(joints))).astype(np.float32).tolist(),
        "contact_ids": [[0, 1]] * rows,
        **{k: rng.uniform(0, 0.01, rows).tolist() for k in ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint",
                                                            "energy")},
        "round": [0 if i < rows // 2 else 1 for i in range(rows)],
        "source": ["seed" if i < rows // 2 else "generated" for i in range(rows)],
        "point_index": list(range(rows)),
        "frames": rng.normal(size=(rows, NUM_FRAMES, len(frames))).astype(np.float32).tolist(),
        "key_frame": [3] * rows, "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "control_hz": [20.0] * rows, "lift_height_m": rng.uniform(0.4, 0.5, rows).tolist(),
        "num_contact_fingers": [3] * rows,
    }
    if engine_labels:  # simulate.require [sapien, mujoco]: both said success (the dataset keeps those only)
        disp = rng.normal(0, 0.01, (rows, 2, 3)) + [0.0, 0.0, 0.45]
        cols.update({"engines": [["sapien", "mujoco"]] * rows, "engine_success": [[True, True]] * rows,
                     "engine_failure_reason": [["ok", "ok"]] * rows,
                     "engine_object_displacement_world_m": disp.tolist(),
                     "engine_object_displacement_m": np.linalg.norm(disp, axis=2).tolist(),
                     "engine_lift_height_m": disp[:, :, 2].tolist()})
    cols["demo_id"] = gen_schema.demo_ids(cols)
    table = pa.Table.from_pydict(cols, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)
    return table


def make_inputs(tmp_path: Path) -> dict:
    work = tmp_path / "work"
    datasets = {hand: _round_dataset(work / "generate" / hand / "round-1" / "dataset.parquet", hand, joints,
                                     6 + 2 * k, k) for k, (hand, joints) in enumerate(sorted(HANDS.items()))}
    index = work / "assets" / "objects.parquet"
    index.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"object_id": list(OBJECTS), "split": list(OBJECTS.values())}), index)
    summary = work / "generate" / "summary.json"
    summary.write_text(json.dumps({"rounds": [
        {"hand": h, "round": r, "size": 4 + r, "new": 2, "proposals": 10 * r, "proposals_kept": 5 * r,
         "rollouts": 5 * r, "success_rate": 0.2 * r, "h_mean": 1.0 + r, "h_std": 0.1, "h_mean_100": 0.5 + r,
         "h_std_100": 0.1} for h in sorted(HANDS) for r in (0, 1)]}))
    return {"work": work, "datasets": datasets, "index": index, "summary": summary}


LICENCES = {"inspire": "CC BY-NC-SA 4.0", "ability": "see vendor"}


def build(tmp_path, inputs, root="releases", version="0.1.0", config_extra=None, **kw):
    """build_release of the two hands' round datasets into ``tmp_path / root`` (``config_extra``:
    more keys of the recorded config, e.g. hands and objects for the sources' hashes)."""
    config = {"seed": 0, "device": "cpu", "release": {"name": "test-release", "version": version},
              **(config_extra or {})}
    return build_release("test-release", version, tmp_path / root,
                         [inputs["work"] / "generate" / h / "round-1" / "dataset.parquet" for h in sorted(HANDS)],
                         [], inputs["index"], 0.25, inputs["work"], inputs["summary"], config,
                         LICENCES, tmp_path / f"receipt-{root}.json",
                         rows_per_group=4, **kw)
