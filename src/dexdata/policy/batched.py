"""Closed-loop evaluation of N episodes at once on the MuJoCo engines (``--backend mujoco`` /
``mjwarp``, docs/benchmark.md "Evaluation backends").

The episodes of a split are the environments' (:mod:`dexdata.envs`): episode i's seed picks the
demonstration :func:`demo_for_seed` (``DexEnv.reset(seed=...)``'s rule), whose scene is the start:
the object at the row's start pose, the hand at the demonstration's first frame, the base frame of
its root values, the horizon its frames plus the filter's hold. All N episodes are one batch of
:func:`dexdata.physics.episodes.episode_batch` (MuJoCo C: N rollouts stepped in turn; MuJoCo
Warp: N worlds of one model). Every control step the policy is queried once for the batch (a torch
batch of N observations: ``qpos`` and the single-view cloud, centred), the chunks go into one
:class:`~dexdata.policy.ensemble.TemporalEnsembler` of N environments, and every episode that is
not done steps its action. The cloud is the environments' camera
(:class:`dexdata.envs.camera.ObjectCamera`, its public ``points``) on the object meshes posed from
the engine's state, the hand's links hiding what is behind them (:func:`hand_occluders`: the hand
model's link collision meshes, posed by the batch's ``hand_link_poses_world``, the engine's link
frames), as the SAPIEN environment's cloud and so the training observations. An episode is done at its horizon or when it failed (a start penetration or
an instability, the env's ``terminated``); its success is the filter's verdict
(:func:`~dexdata.physics.tasks.lift_verdict` / :func:`~dexdata.physics.tasks.articulation_verdict`)
on the engine's observation: the same rule as the SAPIEN env's ``info["success"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
import torch

from dexdata.envs.camera import CameraParams, ObjectCamera, hand_link_meshes
from dexdata.physics import ArticulatedSimObject, SimObject
from dexdata.physics.tasks import articulation_verdict, hold_frames, lift_verdict
from dexdata.policy.ensemble import TemporalEnsembler
from dexdata.seeding import derive_seed


@dataclass(frozen=True)
class EpisodeScene:
    """One episode's start: the demonstration's scene (the env's reset of it)."""

    demo_id: str
    object_id: str
    obj: SimObject | ArticulatedSimObject
    first_frame: np.ndarray  # (6 + A,) the demonstration's frame 0
    base_pose_world: np.ndarray  # (4, 4) the frame of the root values
    key_frame: int | None
    horizon_steps: int  # the demonstration's frames + the filter's hold
    camera_key: tuple  # (object id, mesh scale): episodes of the same key share a camera


def demo_for_seed(demos: Sequence, seed: int):
    """The demonstration an environment resets to with ``seed`` (``DexEnv.reset(seed=...)``):
    ``demos[derive_seed(seed, "envs.episode") % len(demos)]`` of the split's demonstrations sorted
    by ``demo_id``."""
    return demos[derive_seed(int(seed), "envs.episode") % len(demos)]


def release_scenes(source, seeds: Sequence[int]) -> list[EpisodeScene]:
    """The scenes of the episodes ``seeds`` on a :class:`dexdata.envs.source.ReleaseSource`."""
    _, _, verdict = source.physics_params()
    hold = hold_frames(verdict, source.control_hz)
    scenes = []
    for s in seeds:
        demo = demo_for_seed(source.demos, s)
        row = demo.row
        if source.task == "articulation":
            obj = ArticulatedSimObject(source.articulated_dir(row["object_id"]), demo.object_pose_world)
            scale = 1.0
        else:
            obj = SimObject.from_coacd_dir(source.coacd_dir(row["object_id"]), row["object_scale_m"],
                                           row["object_pos_world_m"], row["object_quat_wxyz_world"])
            scale = float(row["object_scale_m"])
        scenes.append(EpisodeScene(demo.demo_id, str(row["object_id"]), obj, np.asarray(demo.frames[0], np.float64),
                                   demo.base_pose_world, int(row["key_frame"]), len(demo.frames) + hold,
                                   (str(row["object_id"]), scale)))
    return scenes


def hand_occluders(batch, model_dir) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The cameras' occluders of ``batch``'s hand: link name -> (vertices, faces) in the link frame
    (:func:`dexdata.envs.camera.hand_link_meshes` of the batch's hand model, ``batch.sim.model``;
    the SAPIEN environment's occluders)."""
    return hand_link_meshes(batch.sim.model, model_dir)


def scene_cameras(scenes: Sequence[EpisodeScene], meshes: Callable[[str], Mapping], params: CameraParams | None = None,
                  kernel_cache=None, occluders: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None
                  ) -> list[ObjectCamera]:
    """One :class:`ObjectCamera` per episode (shared by episodes of the same object and scale):
    ``meshes(object_id)`` gives part name -> trimesh in the part frame at unit scale (the env's
    ``ReleaseSource.object_meshes``), scaled by the scene's mesh scale; ``occluders``: the hand's
    link meshes (:func:`hand_occluders`; None: the object alone)."""
    cameras: dict[tuple, ObjectCamera] = {}
    for sc in scenes:
        if sc.camera_key not in cameras:
            object_id, scale = sc.camera_key
            parts = {n: (np.asarray(m.vertices, np.float64) * scale, np.asarray(m.faces))
                     for n, m in meshes(object_id).items()}
            cameras[sc.camera_key] = ObjectCamera(parts, params, kernel_cache, occluders)
    return [cameras[sc.camera_key] for sc in scenes]


def centred(points_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, P, 3) clouds -> (centred clouds, centroids (N, 3)): the training set's centring
    (:func:`dexdata.policy.data.centre_cloud`; not imported from there, whose module reads
    Parquet: this one runs without pyarrow, ``benchmarks/policy_eval_throughput.py`` on a GPU
    machine; the test checks that the two agree)."""
    centroid = points_world_m.mean(-2)
    return points_world_m - centroid[..., None, :], centroid


def make_verdict(task: str, params, finger_of) -> Callable:
    """observation -> (success, failure reason): the filter's rule of ``task``."""
    rule = lift_verdict if task == "lift" else articulation_verdict
    return lambda obs: rule(obs, params, finger_of)


def run_batch(policy, batch, cameras: Sequence[ObjectCamera], verdict: Callable, decay: float,
              timings: dict[str, float] | None = None) -> list[dict]:
    """The closed loop (module docstring) over ``batch`` (a :func:`~dexdata.physics.episodes.episode_batch`):
    per episode ``steps``, ``success``, ``failure_reason``, ``wall_s`` (the batch's wall time until
    the episode was done, divided by N: episodes share every call). ``timings`` (if given) gets
    the seconds spent in ``physics`` (stepping, reading the state: the hand's link poses too
    where a camera has occluders), ``camera`` and ``policy`` (the network and the ensembling)
    added to it."""
    timings = {} if timings is None else timings
    for k in ("physics", "camera", "policy"):
        timings.setdefault(k, 0.0)
    n = batch.num_episodes
    spec = policy.spec
    if len(cameras) != n:
        raise ValueError(f"{len(cameras)} cameras for {n} episodes")
    ens = TemporalEnsembler(n, spec.horizon, spec.num_dof, decay)
    t0 = time.perf_counter()
    ended_s = np.full(n, np.nan)
    points = np.zeros((n, spec.num_points, 3), np.float32)
    occluded = any(c.occluder_names for c in cameras)
    while True:
        t = time.perf_counter()
        done = batch.done()
        ended_s[done & np.isnan(ended_s)] = t - t0
        if done.all():
            break
        qpos = batch.hand_qpos().astype(np.float32)
        if qpos.shape != (n, spec.num_dof):
            raise ValueError(f"the engine's qpos has shape {qpos.shape}, the policy drives {spec.num_dof} DoF")
        poses = batch.part_poses_world()
        links = batch.hand_link_poses_world() if occluded else [None] * n
        t1 = time.perf_counter()
        for i, pose in enumerate(poses):
            if not done[i]:
                points[i] = cameras[i].points(pose, spec.num_points, links[i])[0]
        t2 = time.perf_counter()
        cloud, centroid = centred(points)
        chunk = policy.chunk(torch.from_numpy(cloud), torch.from_numpy(centroid), torch.from_numpy(qpos))
        actions = ens.step(chunk.detach().cpu().numpy())
        t3 = time.perf_counter()
        batch.step(actions)
        timings["physics"] += (t1 - t) + (time.perf_counter() - t3)
        timings["camera"] += t2 - t1
        timings["policy"] += t3 - t2
    steps = batch.frames()
    rows = []
    for i, obs in enumerate(batch.observations()):
        success, reason = verdict(obs)
        rows.append({"steps": int(steps[i]), "success": bool(success), "failure_reason": str(reason),
                     "wall_s": float(ended_s[i]) / n})
    return rows
