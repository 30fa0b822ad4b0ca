"""Training a benchmark policy, its checkpoints and its training curves.

A checkpoint (``torch.save`` of a plain dict, format :data:`CHECKPOINT_FORMAT`) holds the
:class:`~dexdata.policy.nets.PolicySpec` and weights, the :class:`~dexdata.policy.data.Normaliser`,
the hand and task, the release it was trained from (path and ``content_sha256``), the training
parameters and config, the demonstrations used, the code version and the loss history.
:func:`load_policy` refuses a checkpoint of another hand or task, naming both.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from dexdata import __version__
from dexdata.io import atomic_path
from dexdata.model.train import OptimiserParams
from dexdata.model.train import write_curves as model_write_curves
from dexdata.policy.data import Normaliser, ObservationSet, fit_normaliser
from dexdata.policy.nets import PolicySpec, build_policy

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "dexdata.policy/1"


@dataclass(frozen=True)
class TrainParams(OptimiserParams):
    """A benchmark policy's training (``benchmark.train``): AdamW's steps, batch, learning rate and
    weight decay (:class:`~dexdata.model.train.OptimiserParams` checks them)."""

    steps: int = 2000
    batch_size: int = 64
    lr: float = 1e-3  # config benchmark.train.lr (docs/decisions.md)
    weight_decay: float = 1e-4
    log_every: int = 100


@dataclass
class Policy:
    """A trained policy ready to act: network, normaliser and what it was trained for."""

    net: torch.nn.Module
    spec: PolicySpec
    normaliser: Normaliser
    meta: dict[str, Any]

    def chunk(self, points_centred_m: torch.Tensor, centroid_world_m: torch.Tensor, qpos: torch.Tensor) -> torch.Tensor:
        """Absolute joint targets of the next H steps (B, H, D) from an observation batch:
        ``points_centred_m`` (B, P, 3), ``centroid_world_m`` (B, 3), ``qpos`` (B, D)."""
        n = self.normaliser.tensors(qpos.device)
        state = normalised_state(qpos, centroid_world_m, n)
        delta = self.net.act(points_centred_m.float(), state) * n["delta_std"] + n["delta_mean"]
        return qpos.float()[:, None, :] + delta


def normalised_state(qpos: torch.Tensor, centroid: torch.Tensor, n: dict[str, torch.Tensor]) -> torch.Tensor:
    """[qpos, centroid] standardised: (B, D + 3)."""
    return torch.cat([(qpos.float() - n["state_mean"]) / n["state_std"],
                      (centroid.float() - n["centroid_mean"]) / n["centroid_std"]], -1)


def train_policy(spec: PolicySpec, data: ObservationSet, params: TrainParams, seed: int
                 ) -> tuple[torch.nn.Module, Normaliser, list[dict[str, float]]]:
    """AdamW on the policy's loss over random batches of steps; returns the network, the
    normaliser fitted to ``data`` and one history row per step (every loss term)."""
    if len(data) == 0:
        raise ValueError("no training steps")
    if data.num_dof != spec.num_dof or data.delta.shape[1] != spec.horizon:
        raise ValueError(f"training set of {data.num_dof} DoF x {data.delta.shape[1]} actions, "
                         f"policy of {spec.num_dof} x {spec.horizon}")
    if data.points_centred_m.shape[1] < spec.num_points:
        raise ValueError(f"training clouds have {data.points_centred_m.shape[1]} points, "
                         f"the policy needs {spec.num_points}")
    with torch.random.fork_rng(devices=[]):  # the initial weights, the global generator untouched
        torch.manual_seed(seed % (2**63))
        net = build_policy(spec)
    norm = fit_normaliser(data)
    n = norm.tensors()
    state = normalised_state(data.qpos, data.centroid_world_m, n)
    target = (data.delta - n["delta_mean"]) / n["delta_std"]
    points = data.points_centred_m[:, :spec.num_points]
    gen = torch.Generator().manual_seed((seed + 1) % (2**63))
    opt = torch.optim.AdamW(net.parameters(), lr=params.lr, weight_decay=params.weight_decay)
    history = []
    net.train()
    t0 = time.perf_counter()
    for step in range(params.steps):
        idx = torch.randint(0, len(data), (params.batch_size,), generator=gen)
        terms = net.loss(points[idx], state[idx], target[idx], data.mask[idx], generator=gen)
        if not torch.isfinite(terms["loss"]):
            values = {k: float(v) for k, v in terms.items()}
            raise FloatingPointError(f"policy training diverged at step {step}: {values}")
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        opt.step()
        row = {"step": step, **{k: float(v.detach()) for k, v in terms.items()}}
        history.append(row)
        if params.log_every and (step % params.log_every == 0 or step == params.steps - 1):
            log.info("%s step %d: %s (%.1f s)", spec.kind, step, " ".join(f"{k} {v:.4g}" for k, v in row.items()
                                                                         if k != "step"), time.perf_counter() - t0)
    net.eval()
    return net, norm, history


def save_policy(path: str | Path, net: torch.nn.Module, spec: PolicySpec, norm: Normaliser, params: TrainParams,
                history: list[dict[str, float]], provenance: dict[str, Any]) -> None:
    """Atomically write the checkpoint; ``provenance`` holds ``hand``, ``task``, ``release``,
    ``release_sha256``, ``fraction``, ``demo_ids``, ``config`` (the module docstring)."""
    missing = sorted({"hand", "task", "release_sha256"} - set(provenance))
    if missing:
        raise ValueError(f"policy checkpoint provenance lacks {missing}")
    state = {"format": CHECKPOINT_FORMAT, "spec": spec.to_dict(),
             "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
             "normaliser": norm.to_dict(), "train": asdict(params), "history": history,
             "dexdata_version": __version__, **provenance}
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_policy(path: str | Path, hand: str, task: str) -> Policy:
    """The policy of ``path``, checked to be one of ``hand`` and ``task``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: policy checkpoint is missing")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 (torch raises several types)
        raise ValueError(f"{path}: not a readable checkpoint ({exc})") from exc
    fmt = state.get("format") if isinstance(state, dict) else None
    if fmt != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not a dexdata policy checkpoint (format {fmt!r}, expected {CHECKPOINT_FORMAT!r})")
    if state["hand"] != hand:
        raise ValueError(f"{path}: a policy of hand {state['hand']!r} cannot drive hand {hand!r} "
                         f"(other joints and frame layout): train one for {hand!r}")
    if state["task"] != task:
        raise ValueError(f"{path}: a policy of task {state['task']!r}, not {task!r}")
    spec = PolicySpec.from_dict(state["spec"])
    net = build_policy(spec)
    net.load_state_dict(state["state_dict"])
    net.eval()
    meta = {k: v for k, v in state.items() if k != "state_dict"}
    return Policy(net, spec, Normaliser.from_dict(state["normaliser"]), meta)


def write_curves(history: list[dict[str, float]], csv_path: str | Path, png_path: str | Path, title: str) -> None:
    """Training curves: every loss term per step as CSV, and a PNG (log scale, one line per term):
    :func:`dexdata.model.train.write_curves` over the history's own columns."""
    model_write_curves(history, csv_path, png_path, title, columns=list(history[0]) if history else ["step", "loss"])

