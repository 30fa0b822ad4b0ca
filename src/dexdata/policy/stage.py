"""The benchmark's steps that need no environment (files in, files out), one per rule of
``rules/benchmark.smk``:

- :func:`train`: one policy on a fraction of the training demonstrations -> checkpoint + curves;
- :func:`dexdata.policy.report.write_results` (re-exported): every run -> results table, Markdown,
  scaling PNG (the `report` job imports `dexdata.policy.report` alone: no torch).

The steps that run the benchmark environments (``observations``, ``evaluate``) are in
:mod:`dexdata.policy.stage_envs`: this module imports neither ManiSkill nor SAPIEN nor
:mod:`dexdata.envs`, so the ``train`` and ``report`` jobs (``python -m dexdata.policy train`` /
``report``, whose ``__main__`` imports only the module of the command it runs) do not pay for them
(tests/unit/policy/test_policy_main.py).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import torch

from dexdata.policy.data import observation_set, read_observations
from dexdata.policy.nets import PolicySpec
from dexdata.policy.report import write_results
from dexdata.policy.train import TrainParams, save_policy, train_policy, write_curves
from dexdata.release.verify import release_manifest
from dexdata.seeding import derive_seed

log = logging.getLogger(__name__)

NETWORK_KEYS = ("horizon", "num_points", "global_points", "pointnet_layers", "hidden_layers", "latent_dim")

__all__ = ["release_digest", "train", "write_results"]


def release_digest(release: str | Path) -> str:
    digest = release_manifest(release).get("content_sha256")
    if not digest:
        raise ValueError(f"{release}: the release manifest has no content_sha256")
    return digest


def train(observations: str | Path, release: str | Path, task: str, hand: str, policy: str, fraction: float,
          network: dict[str, Any], train_cfg: dict[str, Any], seed: int, threads: int, out: str | Path,
          curves_csv: str | Path, curves_png: str | Path) -> dict:
    """Train ``policy`` on ``fraction`` of the observation table's training demonstrations."""
    torch.set_num_threads(max(1, threads))
    unknown = sorted(set(network) - set(NETWORK_KEYS))
    if unknown:
        raise ValueError(f"benchmark.network: unknown keys {unknown} (known: {list(NETWORK_KEYS)})")
    table = read_observations(observations)
    data = observation_set(table, int(network["horizon"]), fraction, derive_seed(seed, "policy.subset", task, hand),
                           observations)
    spec = PolicySpec(kind=policy, num_dof=data.num_dof, **{k: tuple(v) if isinstance(v, list) else v
                                                              for k, v in network.items()})
    params = TrainParams(**train_cfg)
    t0 = time.perf_counter()
    net, norm, history = train_policy(spec, data, params, derive_seed(seed, "policy.train", task, hand, policy))
    train_s = time.perf_counter() - t0
    provenance = {"hand": hand, "task": task, "release": str(release), "release_sha256": release_digest(release),
                  "fraction": float(fraction), "demo_ids": data.demo_ids, "total_demos": data.total_demos,
                  "train_s": train_s, "config": {"network": network, "train": train_cfg, "seed": seed}}
    save_policy(out, net, spec, norm, params, history, provenance)
    write_curves(history, curves_csv, curves_png, f"{policy} {task} {hand} ({len(data.demo_ids)} demos)")
    return {"demos": len(data.demo_ids), "steps": len(data), "final_loss": history[-1]["loss"], "train_s": train_s}
