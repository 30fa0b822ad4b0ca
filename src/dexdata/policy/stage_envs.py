"""The benchmark's steps that run the environments (files in, files out), one per rule of
``rules/benchmark.smk``:

- :func:`write_observations`: a release's training demonstrations replayed in the benchmark env
  (:func:`dexdata.envs.replay.observation_table`) -> the observation table;
- :func:`evaluate`: the checkpoint closed-loop in the env (or a MuJoCo engine's batch), N episodes
  per split -> episodes file.

Apart from :mod:`dexdata.policy.stage` (``train``, ``report``): this module imports the
environments (ManiSkill, SAPIEN, warp), which only these two steps use.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Sequence

import torch

from dexdata.envs.replay import observation_table
from dexdata.io import write_parquet
from dexdata.physics.episodes import check_eval_backend
from dexdata.policy.data import check_release_has
from dexdata.policy.report import RUN_META
from dexdata.policy.rollout import evaluate_split
from dexdata.policy.schema import EPISODE_SCHEMA, to_table
from dexdata.policy.stage import release_digest
from dexdata.policy.train import load_policy

log = logging.getLogger(__name__)

__all__ = ["evaluate", "write_observations"]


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
