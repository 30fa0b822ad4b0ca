"""A small real release for the viewer tests: the Inspire hand's model folder (the hands stage's
``build_hand_model``), a box and a cylinder mesh as the prepared objects, round datasets with the
hand's real joint names, published by ``build_release`` into ``<tmp>/data/releases`` with the work
folder ``<tmp>/data/work`` recorded in the manifest's config (as the default workflow does)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import trimesh

from dexdata.config import load_config
from dexdata.generate import schema as gen_schema
from dexdata.hands.folders import load_model_dir
from dexdata.hands.stage import build_hand_model
from dexdata.paths import HAND_MODEL_DIR, OBJECT_PREPARED_DIR
from dexdata.release.stage import build_release

HAND = "inspire"
OBJECTS = {"proc-box-0000": "train", "proc-cylinder-0001": "test"}
NUM_FRAMES = 24
RELEASE = ("test-release", "0.1.0")


def _objects(work: Path) -> None:
    meshes = {"proc-box-0000": trimesh.creation.box(extents=(1.2, 0.8, 1.0)),
              "proc-cylinder-0001": trimesh.creation.cylinder(radius=0.6, height=1.5)}
    for object_id, mesh in meshes.items():
        d = work / OBJECT_PREPARED_DIR.format(object_id=object_id)
        d.mkdir(parents=True, exist_ok=True)
        mesh.export(d / "mesh.obj")
    pq.write_table(pa.table({"object_id": list(OBJECTS), "split": list(OBJECTS.values())}),
                   work / "assets" / "objects.parquet")


def _round(path: Path, joints: list[str], lower: np.ndarray, upper: np.ndarray, rows: int, seed: int) -> None:
    """Approach from above, close the fingers (key frame 12), lift 0.3 m."""
    rng = np.random.default_rng(seed)
    frames = ["x", "y", "z", "a", "b", "c", *joints]
    schema = gen_schema.dataset_schema(HAND, joints, frames, NUM_FRAMES)
    t = np.linspace(0.0, 1.0, NUM_FRAMES)
    traj = np.zeros((rows, NUM_FRAMES, 6 + len(joints)), np.float32)
    for i in range(rows):
        start = rng.normal([0.0, -0.12, 0.12], 0.01)
        traj[i, :, :3] = start + np.outer(np.clip(t * 2, 0, 1), [0.0, 0.07, -0.04]) + np.outer(
            np.clip(t * 2 - 1, 0, 1), [0.0, 0.0, 0.3])
        traj[i, :, 3:6] = rng.normal(0, 0.05, 3)
        close = np.clip((t - 0.3) * 4, 0, 1)[:, None]
        traj[i, :, 6:] = lower + (upper - lower) * (0.2 + 0.6 * close)
    objects = sorted(OBJECTS)
    cols = {
        "object_id": [objects[i % 2] for i in range(rows)], "scale_m": [0.08] * rows, "pose_id": [0] * rows,
        "scene": ["table"] * rows, "hand": [HAND] * rows, "grasp_id": list(range(rows)),
        "object_pos_world_m": [[0.0, 0.0, 0.04]] * rows, "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "root_pos_world_m": traj[:, 12, :3].tolist(), "root_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "joint_pos_rad": traj[:, 12, 6:].tolist(), "contact_ids": [[0, 1]] * rows,
        **{k: rng.uniform(0, 0.01, rows).tolist() for k in ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint", "energy")},
        "round": [0] * rows, "source": ["seed"] * rows, "point_index": list(range(rows)),
        "frames": traj.tolist(), "key_frame": [12] * rows, "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "control_hz": [25.0] * rows, "lift_height_m": rng.uniform(0.25, 0.3, rows).tolist(),
        "num_contact_fingers": [5] * rows,
    }
    cols["demo_id"] = gen_schema.demo_ids(cols)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pydict(cols, schema=schema), path)


def make_release(tmp_path: Path, repo_root: Path, rows: int = 6) -> dict:
    """The release folder, its work folder and the hand's joint names."""
    work = tmp_path / "data" / "work"
    cfg = load_config()
    entry = cfg["hands"]["registry"][HAND]
    model_dir = work / HAND_MODEL_DIR.format(hand=HAND)
    build_hand_model(HAND, entry, repo_root, model_dir)
    _, model, info = load_model_dir(model_dir)
    joints = list(model.actuated)
    lower = np.array([a["lower"] for a in info["actuated"]], np.float32)
    upper = np.array([a["upper"] for a in info["actuated"]], np.float32)
    _objects(work)
    dataset = work / "generate" / HAND / "round-0" / "dataset.parquet"
    _round(dataset, joints, lower, upper, rows, 0)
    summary = work / "generate" / "summary.json"
    summary.write_text(json.dumps({"rounds": [
        {"hand": HAND, "round": 0, "size": rows, "new": rows, "proposals": 0, "proposals_kept": 0, "rollouts": 0,
         "success_rate": 1.0, "h_mean": 1.0, "h_std": 0.1, "h_mean_100": 0.5, "h_std_100": 0.1}]}))
    name, version = RELEASE
    config = {"seed": 0, "device": "cpu", "workdir": "data/work",
              "release": {"name": name, "version": version, "root": "data/releases"}}
    build_release(name, version, tmp_path / "data" / "releases", [dataset], [], work / "assets" / "objects.parquet",
                  0.5, work, summary, config, {HAND: entry["license"]}, tmp_path / "receipt.json", rows_per_group=4)
    return {"release": tmp_path / "data" / "releases" / name / version, "work": work, "joints": joints}
