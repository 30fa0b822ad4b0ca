"""Closed-loop evaluation of a policy in the benchmark environments (:mod:`dexdata.envs`).

One environment per (task, hand, split) (``gym.make("DexLift-<hand>-v1", release=..., split=...,
num_points=..., split_seed=...)``, CPU PhysX; ``split_seed`` the same held-out draw the training
set's observation table was replayed with, so no ``test_seen`` demonstration is trained on); N
episodes, episode i reset with the fixed seed ``derive_seed(seed, "policy.eval", task, hand,
split, i)`` (31 bits, as gymnasium takes it). Every
step the policy sees the observation (``qpos``, the single-view ``object_points_world_m``), gives
a chunk of the next H joint targets, and the env executes the temporally ensembled action
(:class:`~dexdata.policy.ensemble.TemporalEnsembler`). An episode ends when the env says
terminated or truncated; its success is ``info["success"]`` of the last step, with the verdict's
``failure_reason``.

``backend`` (config ``benchmark.backend``): ``sapien`` (the default, the reference) runs the
episodes above, one environment, one episode after another; ``mujoco`` and ``mjwarp`` run all of a
split's episodes as one batch on that engine (:mod:`dexdata.policy.batched`), the same seeds, the
same demonstrations, the policy queried once per step for the batch.
"""

from __future__ import annotations

import logging
import time

import gymnasium as gym
import numpy as np
import torch

from dexdata.envs import env_id  # importing dexdata.envs registers the DexLift-* / DexArticulate-* ids
from dexdata.envs.source import ReleaseSource, in_split
from dexdata.physics.episodes import check_eval_backend, episode_batch
from dexdata.policy.batched import hand_occluders, make_verdict, release_scenes, run_batch, scene_cameras
from dexdata.policy.data import centre_cloud
from dexdata.policy.ensemble import TemporalEnsembler
from dexdata.policy.train import Policy
from dexdata.release.verify import load_release
from dexdata.seeding import derive_seed

log = logging.getLogger(__name__)

TEST_SEEN_FRACTION = 0.2  # the envs' default share of the train objects' demonstrations held out to test_seen

def episode_seed(seed: int, task: str, hand: str, split: str, episode: int) -> int:
    return derive_seed(seed, "policy.eval", task, hand, split, episode) % (2**31)


def _first(x) -> np.ndarray:
    """The first environment's value of an observation entry (torch or numpy, leading num_envs)."""
    x = x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)
    return x[0] if x.ndim and x.shape[0] == 1 else x


def run_episode(env, policy: Policy, seed: int, decay: float) -> dict:
    """One closed-loop episode: ``demo_id``, ``steps``, ``success``, ``failure_reason``, ``wall_s``."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    demo_id = info["demo_id"]
    ens = TemporalEnsembler(1, policy.spec.horizon, policy.spec.num_dof, decay)
    steps, done = 0, False
    while not done:
        qpos = _first(obs["qpos"]).astype(np.float32)
        if qpos.shape != (policy.spec.num_dof,):
            raise ValueError(f"the env's qpos has shape {qpos.shape}, the policy drives {policy.spec.num_dof} DoF")
        pts = _first(obs["object_points_world_m"]).astype(np.float32)[:policy.spec.num_points]
        centred, centroid = centre_cloud(pts)
        chunk = policy.chunk(torch.from_numpy(centred)[None], torch.from_numpy(centroid)[None],
                             torch.from_numpy(qpos)[None])
        action = ens.step(chunk.numpy())
        obs, _, terminated, truncated, info = env.step(torch.as_tensor(action, dtype=torch.float32))
        steps += 1
        done = bool(np.any(_first(terminated))) or bool(np.any(_first(truncated)))
    return {"demo_id": str(demo_id), "steps": steps, "success": bool(np.any(_first(info["success"]))),
            "failure_reason": str(info.get("failure_reason", "")), "wall_s": time.perf_counter() - t0}


def split_size(release: str, task: str, hand: str, split: str, split_seed: int) -> int:
    """Demonstrations of ``split`` (the envs' rule, :func:`dexdata.envs.source.in_split`, at the
    envs' default held-out share)."""
    rows = load_release(release, task, hand).to_table(columns=["demo_id", "split"]).to_pylist()
    return sum(in_split(r["demo_id"], r["split"], split, split_seed, TEST_SEEN_FRACTION) for r in rows)


def evaluate_split(policy: Policy, release: str, task: str, hand: str, split: str, episodes: int, seed: int,
                   split_seed: int, decay: float, backend: str = "sapien", device: str | None = None) -> list[dict]:
    """``episodes`` closed-loop episodes on ``split``: one dict per episode (episode, seed,
    demo_id, steps, success, wall_s); none where the split has no demonstration (a release whose
    objects are all train ones has no ``test_unseen``). ``backend``: module docstring; ``device``:
    the mjwarp backend's warp device (None: cuda when warp sees one)."""
    check_eval_backend(backend)
    if split_size(release, task, hand, split, split_seed) == 0:
        log.warning("%s %s: split %s has no demonstrations in %s: no episodes", task, hand, split, release)
        return []
    if backend != "sapien":
        return evaluate_split_batched(policy, release, task, hand, split, episodes, seed, split_seed, decay, backend,
                                      device)
    env = gym.make(env_id(task, hand), release=str(release), split=split, num_points=policy.spec.num_points,
                   split_seed=split_seed, test_seen_fraction=TEST_SEEN_FRACTION)
    try:
        rows = []
        for i in range(episodes):
            s = episode_seed(seed, task, hand, split, i)
            rows.append({"episode": i, "seed": s, **run_episode(env, policy, s, decay)})
            log.info("%s %s %s episode %d (seed %d): %s in %d steps (%.1f s)", task, hand, split, i, s,
                     rows[-1]["failure_reason"], rows[-1]["steps"], rows[-1]["wall_s"])
        return rows
    finally:
        env.close()


def evaluate_split_batched(policy: Policy, release: str, task: str, hand: str, split: str, episodes: int, seed: int,
                           split_seed: int, decay: float, backend: str, device: str | None = None) -> list[dict]:
    """:func:`evaluate_split` on the ``mujoco`` / ``mjwarp`` engine: the split's episodes as one batch
    (:mod:`dexdata.policy.batched`), the release's physics parameters (and its ``simulate.mujoco``)."""
    source = ReleaseSource(release, task, hand, split, split_seed, TEST_SEEN_FRACTION)
    seeds = [episode_seed(seed, task, hand, split, i) for i in range(episodes)]
    scenes = release_scenes(source, seeds)
    sim, rollout, verdict = source.physics_params()
    options = {} if backend == "mujoco" else {"device": device}
    t0 = time.perf_counter()
    batch = episode_batch(backend, source.hand_model_dir, rollout, sim,
                          (source.config.get("simulate") or {}).get("mujoco"), [sc.obj for sc in scenes],
                          [sc.first_frame for sc in scenes], [sc.base_pose_world for sc in scenes],
                          [sc.key_frame for sc in scenes], [sc.horizon_steps for sc in scenes], **options)
    cameras = scene_cameras(scenes, source.object_meshes, occluders=hand_occluders(batch, source.hand_model_dir))
    results = run_batch(policy, batch, cameras, make_verdict(task, verdict, batch.finger_of), decay)
    log.info("%s %s %s: %d episodes on %s in %.1f s (%s)", task, hand, split, episodes, backend,
             time.perf_counter() - t0, ", ".join(r["failure_reason"] for r in results))
    return [{"episode": i, "seed": s, "demo_id": sc.demo_id, **r}
            for i, (s, sc, r) in enumerate(zip(seeds, scenes, results))]
