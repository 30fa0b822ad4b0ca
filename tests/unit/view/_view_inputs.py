"""A small real release for the viewer tests (the shared builder of ``tests/_small_release.py``):
the Inspire hand's model folder, a box and a cylinder mesh as the prepared objects, a round dataset
with the hand's real joint names over synthetic trajectories (approach from above, close the
fingers, lift 0.3 m), published by ``build_release`` with the work folder ``<tmp>/data/work`` in the
manifest's config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from _small_release import ENERGY_COLUMNS, HAND, hand_model, publish_round, write_objects

OBJECTS = {"proc-box-0000": "train", "proc-cylinder-0001": "test"}
NUM_FRAMES = 24
KEY_FRAME = 12
RELEASE = ("test-release", "0.1.0")


def _trajectories(lower: np.ndarray, upper: np.ndarray, rows: int, rng: np.random.Generator) -> np.ndarray:
    """(rows, NUM_FRAMES, 6 + A): approach from above, close the fingers (key frame 12), lift 0.3 m."""
    t = np.linspace(0.0, 1.0, NUM_FRAMES)
    traj = np.zeros((rows, NUM_FRAMES, 6 + len(lower)), np.float32)
    for i in range(rows):
        start = rng.normal([0.0, -0.12, 0.12], 0.01)
        traj[i, :, :3] = start + np.outer(np.clip(t * 2, 0, 1), [0.0, 0.07, -0.04]) + np.outer(
            np.clip(t * 2 - 1, 0, 1), [0.0, 0.0, 0.3])
        traj[i, :, 3:6] = rng.normal(0, 0.05, 3)
        close = np.clip((t - 0.3) * 4, 0, 1)[:, None]
        traj[i, :, 6:] = lower + (upper - lower) * (0.2 + 0.6 * close)
    return traj


def make_release(tmp_path: Path, repo_root: Path, rows: int = 6) -> dict:
    """The release folder, its work folder and the hand's joint names."""
    work = tmp_path / "data" / "work"
    _, model, info, entry = hand_model(work, HAND, repo_root)
    joints = list(model.actuated)
    lower = np.array([a["lower"] for a in info["actuated"]], np.float32)
    upper = np.array([a["upper"] for a in info["actuated"]], np.float32)
    write_objects(work, {"proc-box-0000": trimesh.creation.box(extents=(1.2, 0.8, 1.0)),
                         "proc-cylinder-0001": trimesh.creation.cylinder(radius=0.6, height=1.5)}, OBJECTS)
    rng = np.random.default_rng(0)
    traj = _trajectories(lower, upper, rows, rng)
    objects = sorted(OBJECTS)
    columns = {"object_id": [objects[i % 2] for i in range(rows)], "scale_m": [0.08] * rows,
               "object_pos_world_m": [[0.0, 0.0, 0.04]] * rows,
               **{k: rng.uniform(0, 0.01, rows).tolist() for k in ENERGY_COLUMNS},
               "lift_height_m": rng.uniform(0.25, 0.3, rows).tolist(), "num_contact_fingers": [5] * rows}
    release, _ = publish_round(tmp_path, work, joints, traj, [KEY_FRAME] * rows, columns, RELEASE, entry["license"], 0)
    return {"release": release, "work": work, "joints": joints}
