"""Helpers of the debias tests: constructed hand poses and grasp tables (imported by the tests)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import torch

SCALE_M = 0.08


def mid_joints(hand) -> np.ndarray:
    """(A,) a mid-range joint configuration [rad]."""
    lo, hi = (t.numpy() for t in hand.kin.joint_limits())
    return 0.5 * (lo + hi)


def pose_pointing_at(hand, target_world_m: np.ndarray, direction_world: np.ndarray, q: np.ndarray,
                     distance_m: float, roll_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Root (position (3,), quaternion wxyz (4,)) that puts the palm centre ``distance_m`` before
    ``target_world_m`` with the heading along the unit ``direction_world``."""
    from scipy.spatial.transform import Rotation

    from dexdata.grasp.hand import matrix_to_quat_wxyz

    f64 = dict(dtype=torch.float64)
    with torch.no_grad():
        c0, v0, _ = hand.rays_world(torch.zeros(1, 3, **f64), torch.eye(3, **f64)[None],
                                    torch.as_tensor(q[None], **f64))
    c0, v0 = c0[0].numpy(), v0[0].numpy()
    d = np.asarray(direction_world, np.float64) / np.linalg.norm(direction_world)
    align, _ = Rotation.align_vectors(d[None], v0[None])
    rot = (Rotation.from_rotvec(d * roll_rad) * align).as_matrix()
    pos = np.asarray(target_world_m) - distance_m * d - rot @ c0
    return pos, matrix_to_quat_wxyz(rot[None])[0]


def grasp_rows_table(hand, rows: list[dict], joint_names: list[str] | None = None) -> pa.Table:
    """A grasp table (the seed stage's pose columns and metadata) of ``rows``; each row gives
    object_id, object pose, root pose and ``q`` (in the hand's joint order)."""
    from dexdata.grasp.schema import GRASP_FIELDS, grasp_schema

    names = joint_names or hand.joint_names
    order = [hand.joint_names.index(n) for n in names]
    cols = {f.name: [] for f in GRASP_FIELDS}
    for i, r in enumerate(rows):
        vals = {
            "object_id": r["object_id"], "scale_m": r.get("scale_m", SCALE_M), "pose_id": r.get("pose_id", 0),
            "scene": "table", "hand": r.get("hand", hand.name), "grasp_id": i,
            "object_pos_world_m": list(map(float, r["object_pos_world_m"])),
            "object_quat_wxyz_world": list(map(float, r["object_quat_wxyz_world"])),
            "root_pos_world_m": list(map(float, r["root_pos_world_m"])),
            "root_quat_wxyz_world": list(map(float, r["root_quat_wxyz_world"])),
            "joint_pos_rad": [float(r["q"][k]) for k in order], "contact_ids": [0, 1, 2, 3],
            "e_fc": 0.0, "e_dis": 0.0, "e_sdf": 0.0, "e_self": 0.0, "e_joint": 0.0, "energy": 0.0,
        }
        for k, v in vals.items():
            cols[k].append(v)
    return pa.Table.from_pydict(cols, schema=grasp_schema({hand.name: list(names)}))
