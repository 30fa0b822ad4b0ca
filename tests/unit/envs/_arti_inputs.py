"""A small real articulation release for the environment tests: the scripted drawer pull of
``tests/unit/physics/test_sapien_articulation.py`` (procedural ``drawer`` seed 4, on the table
turned +90 deg about z; the Inspire hand hooks the bar and pulls 0.15 m: approach 10 frames, close
12, pull 30), labelled by the real SAPIEN filter (``simulate_articulation``), published by
``build_release`` from the articulation stages' three tables (key poses, trajectories, labels).
Also a hook that never closes (the fingers stay open while the hand pulls), which the filter
rejects and so the release leaves out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from dexdata.config import REPO_ROOT, load_config
from dexdata.hands.folders import load_model_dir
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.stage import build_hand_model
from dexdata.motion.euler import continuous_euler_xyz
from dexdata.objects.articulated import read_articulation, write_articulated
from dexdata.paths import ARTI_OBJECT_DIR, HAND_MODEL_DIR
from dexdata.physics import ArticulatedSimObject, Trajectory, simulate_articulation
from dexdata.release.stage import build_release

HAND = "inspire"
OBJECT_ID = "art-drawer-0004"
HOOK_RAD = -0.8
ROT_HAND_OBJ = np.stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]], axis=1).astype(np.float64)
HANDLE_ROOT_M = np.array([-0.004, 0.130, 0.0375])
APPROACH_ROOT = np.array([0.0, 0.0, -1.0])
PULL_M = 0.15


def drawer_pull(obj: ArticulatedSimObject, open_q: np.ndarray, grip_q: np.ndarray) -> Trajectory:
    inter = read_articulation(obj.folder)["interactable"]
    key = np.eye(4)
    key[:3, :3] = ROT_HAND_OBJ
    key[:3, 3] = np.asarray(inter["handle_pos_obj_m"]) - ROT_HAND_OBJ @ HANDLE_ROOT_M
    poses, qs = [], []
    for i in range(10):
        shift = np.eye(4)
        shift[:3, 3] = ROT_HAND_OBJ @ APPROACH_ROOT * (1 - i / 9) * 0.03
        poses.append(shift @ key)
        qs.append(open_q)
    for i in range(12):
        poses.append(key)
        qs.append(open_q + (i + 1) / 12 * (grip_q - open_q))
    key_frame = len(poses) - 1
    axis = np.asarray(inter["axis_obj"], np.float64)
    for i in range(30):
        motion = np.eye(4)
        motion[:3, 3] = axis * inter["opening_sign"] * PULL_M * (i + 1) / 30
        poses.append(motion @ key)
        qs.append(grip_q)
    world = np.asarray(obj.pose_world) @ np.asarray(poses)
    frames = np.concatenate([world[:, :3, 3], continuous_euler_xyz(world[:, :3, :3]), np.asarray(qs)], axis=1)
    return Trajectory(frames.astype(np.float32), key_frame)


def make_articulation_release(tmp_path: Path) -> dict:
    work = tmp_path / "data" / "work"
    cfg = load_config()
    entry = cfg["hands"]["registry"][HAND]
    model_dir = work / HAND_MODEL_DIR.format(hand=HAND)
    build_hand_model(HAND, entry, REPO_ROOT, model_dir)
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    open_q = np.zeros(kin.num_actuated)
    hook_q = open_q.copy()
    hook_q[2:] = HOOK_RAD  # index to pinky MCP
    folder = work / ARTI_OBJECT_DIR.format(arti_id=OBJECT_ID)
    write_articulated("drawer", 4, folder)
    obj = ArticulatedSimObject.on_table(folder, yaw_rad=np.pi / 2)
    trajs = [drawer_pull(obj, open_q, hook_q), drawer_pull(obj, open_q, open_q)]
    results = simulate_articulation(model_dir, trajs, [obj, obj])
    joints, n = list(model.actuated), len(trajs)
    frames = ["x", "y", "z", "a", "b", "c", *joints]
    key = {"object_id": [OBJECT_ID] * n, "hand": [HAND] * n, "grasp_id": list(range(n))}
    pose = np.asarray(obj.pose_world)
    quat = [float(np.cos(np.pi / 4)), 0.0, 0.0, float(np.sin(np.pi / 4))]
    tables = {
        "seed": pa.table({**key, "root_pos_world_m": [t.frames[t.key_frame, :3].tolist() for t in trajs],
                          "root_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
                          "joint_pos_rad": [t.frames[t.key_frame, 6:].tolist() for t in trajs],
                          **{e: [0.0] * n for e in ("e_tws", "e_dis", "e_sdf", "e_self", "e_joint")}},
                         metadata={"dexdata.joint_names": json.dumps({HAND: joints})}),
        "traj": pa.table({**key, "frames": pa.array([t.frames.tolist() for t in trajs], pa.list_(
                              pa.list_(pa.float32(), len(frames)), len(trajs[0].frames))),
                          "key_frame": [t.key_frame for t in trajs], "control_hz": [25.0] * n,
                          "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
                          "object_pos_world_m": [pose[:3, 3].tolist()] * n, "object_quat_wxyz_world": [quat] * n},
                         metadata={"dexdata.frame_names": json.dumps({HAND: frames})}),
        "sim": pa.table({**key, "success": [r.success for r in results], "joint_name": [r.joint_name for r in results],
                         "opening": [r.opening for r in results],
                         "num_contact_fingers": [r.num_contact_fingers for r in results]}),
    }
    paths = []
    for name, t in tables.items():
        p = work / "articulation" / f"{name}.parquet"
        p.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(t, p)
        paths.append(p)
    (work / "assets").mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"object_id": pa.array([], pa.string()), "split": pa.array([], pa.string())}),
                   work / "assets" / "objects.parquet")
    summary = work / "generate" / "summary.json"
    summary.parent.mkdir(parents=True, exist_ok=True)
    summary.write_text(json.dumps({"rounds": []}))
    config = {"seed": 0, "device": "cpu", "workdir": "data/work",
              "objects": {"sources": [], "sim": cfg["objects"]["sim"]},
              "simulate": {k: cfg["simulate"][k] for k in ("backend", "lift", "rollout")},
              "release": {"name": "arti-release", "version": "0.1.0", "root": "data/releases"}}
    build_release("arti-release", "0.1.0", tmp_path / "data" / "releases", [], [tuple(paths)],
                  work / "assets" / "objects.parquet", 0.0, work, summary, config, {HAND: entry["license"]},
                  tmp_path / "receipt.json", rows_per_group=4)
    return {"release": tmp_path / "data" / "releases" / "arti-release" / "0.1.0", "results": results,
            "demo_id": f"articulation/{HAND}/{OBJECT_ID}/1/-1/0"}
