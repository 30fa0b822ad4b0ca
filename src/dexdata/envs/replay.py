"""Every demonstration of a release's split replayed in its benchmark environment, one row per
control step: what a policy is trained on (:func:`observation_table`).

A replay resets the environment to the demonstration (``options={"demo_id": ...}``) and steps it
with the demonstration's frames, then the last frame for the filter's hold (``horizon_steps`` in
all). Row ``step`` holds the observation the policy sees before the step (``qpos``,
``object_points_world_m``, ``object_pose_world``, articulation also ``part_qpos``), the ``action``
taken (that step's frame, the release's layout), ``step_success`` (the environment's
``info["success"]`` after the step) and ``success`` (the replay's verdict at its last step, the same
on every row of the demonstration).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow as pa

from dexdata.envs.tasks import env_id
from dexdata.tables import column, table_schema

OBSERVATION_TABLE_VERSION = "2"  # 2: the hand occludes the cloud (1: the object alone)


def observation_schema(task: str, num_dof: int, num_points: int) -> pa.Schema:
    """The columns of :func:`observation_table` (fixed-size lists: one hand's width, ``num_points``)."""
    fields = [
        column("demo_id", pa.string(), "", "the demonstration replayed"),
        column("step", pa.int32(), "", "control step: 0 is the state after the reset"),
        column("object_id", pa.string(), "", "object id"),
        column("split", pa.string(), "", "benchmark split: train | test_seen | test_unseen"),
        column("qpos", pa.list_(pa.float32(), num_dof), "m | rad",
               "hand joints before the step: root x, y, z, a, b, c (base frame), then the actuated joints"),
        column("object_points_world_m", pa.list_(pa.list_(pa.float32(), 3), num_points), "m",
               "ray-cast single-view object points before the step, the hand's links occluding (world frame)"),
        column("object_pose_world", pa.list_(pa.float32(), 7), "m | 1",
               "object frame before the step: position, quaternion (w, x, y, z)"),
    ]
    if task == "articulation":
        fields.append(column("part_qpos", pa.float32(), "rad | m", "interactable joint value before the step"))
    fields += [
        column("action", pa.list_(pa.float32(), num_dof), "m | rad", "the step's drive targets (one trajectory frame)"),
        column("step_success", pa.bool_(), "", "the filter's verdict on the rollout after this step"),
        column("success", pa.bool_(), "", "the replay's verdict at its last step (every row of the demonstration)"),
    ]
    return table_schema("envs.observations", OBSERVATION_TABLE_VERSION, fields, {"dexdata.task": task})


def observation_table(release: str | Path, task: str, hand: str, split: str = "train", num_points: int = 512,
                      seed: int = 0, **env_kwargs) -> pa.Table:
    """One row per control step of each demonstration of ``split`` replayed in
    ``env_id(task, hand)`` (module docstring); ``seed``: the split's held-out draw (the
    environment's ``split_seed``); ``env_kwargs``: more environment arguments (``camera``, ...)."""
    env = gym.make(env_id(task, hand), release=str(release), split=split, num_points=num_points, split_seed=seed,
                   **env_kwargs)
    base = env.unwrapped
    try:
        num_dof = 6 + base.simulator.num_actuated
        cols: dict[str, list] = {f.name: [] for f in observation_schema(task, num_dof, num_points)}
        for demo in base.source.demos:
            obs, info = env.reset(options={"demo_id": demo.demo_id})
            frames = demo.frames
            actions = np.concatenate([frames, np.repeat(frames[-1:], info["horizon_steps"] - len(frames), axis=0)])
            first = len(cols["step"])
            for step, action in enumerate(actions):
                cols["demo_id"].append(demo.demo_id)
                cols["step"].append(step)
                cols["object_id"].append(str(demo.row["object_id"]))
                cols["split"].append(split)
                cols["qpos"].append(obs["qpos"][0].numpy())
                cols["object_points_world_m"].append(obs["object_points_world_m"][0].numpy())
                cols["object_pose_world"].append(obs["object_pose_world"][0].numpy())
                if task == "articulation":
                    cols["part_qpos"].append(float(obs["part_qpos"][0, 0]))
                cols["action"].append(np.asarray(action, np.float32))
                obs, _, _, _, info = env.step(action)
                cols["step_success"].append(bool(info["success"][0]))
            cols["success"].extend([cols["step_success"][-1]] * (len(cols["step"]) - first))
    finally:
        env.close()
    schema = observation_schema(task, num_dof, num_points)
    arrays = []
    for f in schema:
        values = cols[f.name]
        if f.name == "object_points_world_m":
            flat = pa.array(np.asarray(values, np.float32).reshape(-1), pa.float32())
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.FixedSizeListArray.from_arrays(flat, 3), num_points))
        elif pa.types.is_fixed_size_list(f.type):
            flat = pa.array(np.asarray(values, np.float32).reshape(-1), pa.float32())
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, f.type.list_size))
        else:
            arrays.append(pa.array(values, f.type))
    return pa.Table.from_arrays(arrays, schema=schema)
