"""A small observation table (the contract of dexdata.envs.replay.observation_table), written as a
real Parquet file: demonstrations whose actions move the hand's root towards the object and close
the joints, over a cloud that sits where the object is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

NUM_DOF = 8  # 6 root + 2 joints
NUM_POINTS = 32


def observation_table(demos: int = 6, steps: int = 12, seed: int = 0, split: str = "train") -> pa.Table:
    rng = np.random.default_rng(seed)
    rows = {k: [] for k in ("demo_id", "step", "object_id", "split", "qpos", "object_points_world_m", "action",
                            "success")}
    for d in range(demos):
        obj = rng.uniform(-0.1, 0.1, 3) + [0, 0, 0.05]
        cloud = obj + rng.normal(0, 0.02, (NUM_POINTS, 3))
        q = np.concatenate([obj + [0, 0, 0.2], rng.normal(0, 0.1, 3), [0.0, 0.0]])
        for t in range(steps):
            target = q.copy()
            target[:3] += (obj - q[:3]) * 0.2
            target[6:] = np.minimum(target[6:] + 0.1, 1.0)
            rows["demo_id"].append(f"lift/test/obj{d % 3}/{d}")
            rows["step"].append(t)
            rows["object_id"].append(f"obj{d % 3}")
            rows["split"].append(split)
            rows["qpos"].append(q.astype(np.float32).tolist())
            rows["object_points_world_m"].append(cloud.astype(np.float32).tolist())
            rows["action"].append(target.astype(np.float32).tolist())
            rows["success"].append(True)
            q = target
    return pa.Table.from_pydict(rows, schema=pa.schema([
        ("demo_id", pa.string()), ("step", pa.int32()), ("object_id", pa.string()), ("split", pa.string()),
        ("qpos", pa.list_(pa.float32(), NUM_DOF)),
        ("object_points_world_m", pa.list_(pa.list_(pa.float32(), 3), NUM_POINTS)),
        ("action", pa.list_(pa.float32(), NUM_DOF)), ("success", pa.bool_())]))


def write_observations(path: Path, **kw) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(observation_table(**kw), path)
    return path
