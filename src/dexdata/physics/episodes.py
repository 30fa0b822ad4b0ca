"""Closed-loop episode batches of the MuJoCo engines, engines imported on first use: what the
benchmark's evaluation steps with ``--backend mujoco`` / ``--backend mjwarp`` (docs/benchmark.md,
"Evaluation backends").

``episode_batch(backend, ...)`` makes one batch of N episodes (one hand, each episode its own
object, first frame, base pose, key frame and horizon) on the engine ``backend``:

* ``mujoco``: :class:`dexdata.physics.mujoco.episode.MujocoEpisodeBatch` (N MuJoCo C rollouts on the
  CPU, stepped in turn);
* ``mjwarp``: :class:`dexdata.physics.mjwarp.episode.MjwarpEpisodeBatch` (N worlds of one MuJoCo Warp
  model: a GPU, or warp's CPU device; lift only).

Both take the same scene the filter's backend of that name builds (the mujoco backend's model
builder and :class:`~dexdata.physics.mujoco.params.MujocoParams`) and give the same batched
interface: ``num_episodes``, ``finger_of``, ``step(actions (N, 6 + A))``, ``done()``, ``frames()``,
``hand_qpos()``, ``part_poses_world()``, ``object_heights_m()``, ``observations()``. SAPIEN's
episodes are the :mod:`dexdata.envs` environments (one per process), not a batch here.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Any, Mapping, Sequence

from dexdata.errors import ConfigError
from dexdata.physics.params import RolloutParams, SimParams

EVAL_BACKENDS = ("sapien", "mujoco", "mjwarp")  # benchmark.backend: sapien is the dexdata.envs environments
EPISODE_MODULES = {  # backend -> (module of its batch class, the class, the Python package its engine needs)
    "mujoco": ("dexdata.physics.mujoco.episode", "MujocoEpisodeBatch", "mujoco"),
    "mjwarp": ("dexdata.physics.mjwarp.episode", "MjwarpEpisodeBatch", "mujoco_warp"),
}


class UnknownEvalBackend(ConfigError, ValueError):
    """``benchmark.backend`` names no evaluation backend (a ConfigError: one line from the CLI)."""


class EngineNotInstalled(ConfigError, ImportError):
    """The evaluation backend's engine package is not installed."""


def check_eval_backend(name: str) -> str:
    """``name`` if the benchmark can evaluate on it here; :class:`UnknownEvalBackend` (a ValueError)
    for an unknown backend, listing the known ones, :class:`EngineNotInstalled` (an ImportError)
    naming the missing package for one whose engine is not installed."""
    if name not in EVAL_BACKENDS:
        raise UnknownEvalBackend(f"unknown benchmark evaluation backend {name!r}; known: {', '.join(EVAL_BACKENDS)}")
    if name in EPISODE_MODULES:
        package = EPISODE_MODULES[name][2]
        if importlib.util.find_spec(package) is None:
            pip = package.replace("_", "-")
            raise EngineNotInstalled(f"benchmark evaluation backend {name!r} needs the {package!r} package, "
                                     f"which is not installed (pip install {pip}; environments/requirements.txt "
                                     f"pins it)")
    return name


def episode_batch(backend: str, hand_model_dir: str | Path, rollout: RolloutParams, sim: SimParams,
                  mujoco: Mapping[str, Any] | None, objects: Sequence, first_frames, base_poses_world, key_frames,
                  horizon_steps, **options):
    """A batch of N episodes on ``backend`` (module docstring); ``options``: the batch class's own
    keyword arguments (mjwarp: ``device``, ``slots``, ``batch``, ``buffers``, ``kernel_cache``).

    Args:
        hand_model_dir: the hand's ``hand_model`` folder. rollout, sim: the filter's parameters
            (the release's). mujoco: MuJoCo's constants (config ``simulate.mujoco``; None: defaults).
        objects, first_frames, base_poses_world, key_frames, horizon_steps: one per episode.
    """
    check_eval_backend(backend)
    if backend not in EPISODE_MODULES:
        raise ValueError(f"backend {backend!r} has no episode batch: its episodes are the dexdata.envs environments")
    module, cls, _ = EPISODE_MODULES[backend]
    batch_class = getattr(importlib.import_module(module), cls)
    core = importlib.import_module("dexdata.physics.mujoco.rollout")
    params = importlib.import_module("dexdata.physics.mujoco.params")
    sim_core = core.MujocoRollout(hand_model_dir, rollout, sim, params.as_mujoco_params(mujoco))
    return batch_class(sim_core, objects, first_frames, base_poses_world, key_frames, horizon_steps, **options)
