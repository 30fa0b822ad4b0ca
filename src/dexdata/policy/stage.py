"""The benchmark's steps (files in, files out), one per rule of ``rules/benchmark.smk``:

- :func:`write_observations`: a release's training demonstrations replayed in the benchmark env
  (:func:`dexdata.envs.replay.observation_table`) -> the observation table;
- :func:`train`: one policy on a fraction of the training demonstrations -> checkpoint + curves;
- :func:`evaluate`: the checkpoint closed-loop in the env, N episodes per split -> episodes file;
- :func:`dexdata.policy.report.write_results`: every run -> results table, Markdown, scaling PNG.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any, Sequence

import torch

from dexdata.envs.replay import observation_table
from dexdata.io import write_parquet
from dexdata.physics.episodes import check_eval_backend
from dexdata.policy.data import check_release_has, observation_set, read_observations
from dexdata.policy.nets import PolicySpec
from dexdata.policy.report import RUN_META, write_results
from dexdata.policy.rollout import evaluate_split
from dexdata.policy.schema import EPISODE_SCHEMA, to_table
from dexdata.policy.train import TrainParams, load_policy, save_policy, train_policy, write_curves
from dexdata.release.verify import release_manifest
from dexdata.seeding import derive_seed

log = logging.getLogger(__name__)

NETWORK_KEYS = ("horizon", "num_points", "global_points", "pointnet_layers", "hidden_layers", "latent_dim")

__all__ = ["evaluate", "train", "write_observations", "write_results"]


def release_digest(release: str | Path) -> str:
    digest = release_manifest(release).get("content_sha256")
    if not digest:
        raise ValueError(f"{release}: the release manifest has no content_sha256")
    return digest


def write_observations(release: str | Path, task: str, hand: str, num_points: int, split_seed: int,
                       out: str | Path) -> dict:
    """The train split of ``task`` / ``hand`` as the env observes it (one row per control step)."""
    check_release_has(release, task, hand)
    table = observation_table(str(release), task, hand, "train", num_points, split_seed)
    if table.num_rows == 0:
        raise ValueError(f"{release}: no train-split {task} demonstrations of {hand!r} to learn from "
                         "(every demonstration of this task and hand is a test one)")
    write_parquet(out, table)
    ok = table.filter(table.column("success"))
    return {"rows": table.num_rows, "demos": len(set(table.column("demo_id").to_pylist())),
            "replayed_successfully": len(set(ok.column("demo_id").to_pylist()))}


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


def evaluate(model: str | Path, release: str | Path, task: str, hand: str, splits: Sequence[str], episodes: int,
             seed: int, split_seed: int, temporal_decay: float, threads: int, out: str | Path,
             backend: str = "sapien") -> dict:
    """``episodes`` closed-loop episodes per split on ``backend`` (``sapien``: the dexdata.envs
    environments, the reference; ``mujoco`` / ``mjwarp``: one batch per split,
    :mod:`dexdata.policy.batched`); the run's training facts in the file's metadata."""
    torch.set_num_threads(max(1, threads))
    check_eval_backend(backend)
    policy = load_policy(model, hand, task)
    digest = release_digest(release)
    if policy.meta["release_sha256"] != digest:
        raise ValueError(f"{model}: trained on release content {policy.meta['release_sha256'][:12]}, "
                         f"not {release} ({digest[:12]})")
    base = {"task": task, "hand": hand, "policy": policy.spec.kind, "fraction": float(policy.meta["fraction"]),
            "train_demos": len(policy.meta["demo_ids"])}
    rows = []
    for split in splits:
        rows += [{**base, "split": split, **r}
                 for r in evaluate_split(policy, str(release), task, hand, split, episodes, seed, split_seed,
                                        temporal_decay, backend)]
    table = to_table(rows, EPISODE_SCHEMA)
    run = {**base, "splits": list(splits), "backend": backend, "release_sha256": digest,
           "train_steps": len(policy.meta["history"]), "final_loss": policy.meta["history"][-1]["loss"],
           "train_s": policy.meta["train_s"]}
    table = table.replace_schema_metadata({**table.schema.metadata, RUN_META: json.dumps(run, sort_keys=True)})
    write_parquet(out, table)
    return {s: sum(r["success"] for r in rows if r["split"] == s) for s in splits}

