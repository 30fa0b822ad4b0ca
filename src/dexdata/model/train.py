"""Training DexSimple: the loop, checkpoints that say what made them, and training curves.

A checkpoint (``torch.save`` of a plain dict) holds the network's :class:`ModelSpec` and weights,
the hand's name and joint names, the pose codec's length scale, the training parameters, the
sha256 of the training set (:meth:`PoseSet.digest`) and of the resolved config block, the code
version, and the loss history. :func:`load_checkpoint` refuses a checkpoint of another hand.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dexdata import __version__
from dexdata.grasp.hand import HandGeometry
from dexdata.io import atomic_path, write_figure_png
from dexdata.model.cvae import Conditions, DexSimple, ModelSpec
from dexdata.model.data import PoseSet
from dexdata.model.losses import TERMS, LossWeights, contact_mask, dexsimple_losses
from dexdata.model.pose import PoseCodec

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "dexdata.dexsimple/1"


@dataclass(frozen=True)
class OptimiserParams:
    """The optimiser loop's parameters every trainer shares (DexSimple here, the benchmark's
    policies in :mod:`dexdata.policy.train`); a trainer's own parameters subclass it, redeclaring
    fields to give its defaults (a redeclared field keeps its place: ``asdict`` order is the
    subclass's declaration order after these three)."""

    steps: int = 300
    batch_size: int = 64
    lr: float = 1e-3

    def __post_init__(self):
        bad = [f"{k}={getattr(self, k)}" for k, ok in (("steps", self.steps >= 1), ("batch_size", self.batch_size >= 1),
                                                        ("lr", self.lr > 0)) if not ok]
        if bad:
            raise ValueError(f"bad training parameters {', '.join(bad)} (steps and batch_size >= 1, lr > 0): {self}")

    @classmethod
    def from_config(cls, cfg: dict[str, Any], block: str):
        """An instance from a config block; ValueError naming ``block`` and its unknown keys."""
        unknown = sorted(set(cfg) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"{block}: unknown keys {unknown} (known: {sorted(cls.__dataclass_fields__)})")
        return cls(**cfg)


@dataclass(frozen=True)
class TrainParams(OptimiserParams):
    """DexSimple's training (``generate.train``): the optimiser's, the loss weights, the contact
    threshold [m] of the contact loss."""

    steps: int = 300
    batch_size: int = 64
    lr: float = 1e-3
    weights: LossWeights = field(default_factory=LossWeights)
    contact_threshold_m: float = 0.005
    log_every: int = 50

    @classmethod
    def from_config(cls, cfg: dict[str, Any], block: str = "generate.train") -> "TrainParams":
        cfg = dict(cfg)
        weights = LossWeights(**cfg.pop("weights", {}))
        return super().from_config({**cfg, "weights": weights}, block)


def config_hash(cfg: Any) -> str:
    return hashlib.sha256(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()


def _batch(data: PoseSet, idx: torch.Tensor) -> tuple[torch.Tensor, Conditions]:
    obj = data.item_index[idx]
    cond = Conditions(obj_index=obj, point_index=None if data.point_index is None else data.point_index[idx],
                      key_pose=data.x[idx, -1], task=None if data.task is None else data.task[obj])
    return data.x[idx], cond


def train_dexsimple(model: DexSimple, hand: HandGeometry, codec: PoseCodec, data: PoseSet, params: TrainParams,
                    seed: int) -> list[dict[str, float]]:
    """Adam on the weighted losses; returns one history row per step (every term, unweighted)."""
    if len(data) == 0:
        raise ValueError("no training poses")
    device = data.x.device
    gen = torch.Generator(device="cpu").manual_seed(seed % (2**63))
    dev_gen = torch.Generator(device=device).manual_seed((seed + 1) % (2**63))
    opt = torch.optim.Adam(model.parameters(), lr=params.lr)
    history = []
    model.train()
    t0 = time.perf_counter()
    n = len(data)
    frames = data.x.shape[1]
    masks = None
    if params.weights.dis:  # the data poses' contacts, once: (M, F, C)
        masks = torch.cat([contact_mask(hand, codec, data.x[s:s + 256],
                                        data.contact_points[data.item_index[s:s + 256]].repeat_interleave(frames, 0),
                                        params.contact_threshold_m).reshape(-1, frames, hand.num_contacts)
                           for s in range(0, n, 256)])
    for step in range(params.steps):
        idx = torch.randint(0, n, (params.batch_size,), generator=gen).to(device)
        x, cond = _batch(data, idx)
        x_hat, mu, logvar = model(data.net_points, x, cond, generator=dev_gen)
        terms = dexsimple_losses(hand, codec, x, x_hat, mu, logvar, data.points_objc_m[cond.obj_index],
                                 params.weights, params.contact_threshold_m,
                                 None if masks is None else masks[idx].reshape(-1, hand.num_contacts),
                                 None if data.contact_points_objc_m is None else data.contact_points[cond.obj_index])
        if not torch.isfinite(terms["loss"]):
            raise FloatingPointError(f"DexSimple training diverged at step {step}: "
                                     f"{ {k: float(v) for k, v in terms.items()} }")
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        opt.step()
        row = {"step": step, **{k: float(terms[k].detach()) for k in (*TERMS, "loss")}}
        history.append(row)
        if params.log_every and (step % params.log_every == 0 or step == params.steps - 1):
            log.info("step %d: %s (%.1f s)", step, " ".join(f"{k} {row[k]:.4g}" for k in (*TERMS, "loss")),
                     time.perf_counter() - t0)
    model.eval()
    return history


def save_checkpoint(path: str | Path, model: DexSimple, hand: HandGeometry, codec: PoseCodec, params: TrainParams,
                    history: list[dict[str, float]], provenance: dict[str, Any]) -> None:
    """Atomically write the checkpoint (see the module docstring)."""
    state = {
        "format": CHECKPOINT_FORMAT, "trained": True, "spec": model.spec.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "hand": hand.name, "joint_names": list(hand.joint_names), "pos_scale_m": codec.pos_scale_m,
        "train": {**asdict(params), "weights": asdict(params.weights)}, "history": history,
        "dexdata_version": __version__, "provenance": provenance,
    }
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def save_untrained(path: str | Path, hand: HandGeometry, provenance: dict[str, Any]) -> None:
    """A checkpoint that says there was nothing to train on (``trained: false``, no weights)."""
    state = {"format": CHECKPOINT_FORMAT, "trained": False, "hand": hand.name, "joint_names": list(hand.joint_names),
             "dexdata_version": __version__, "provenance": provenance, "history": []}
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


@dataclass
class Checkpoint:
    model: DexSimple | None  # None: an untrained checkpoint (empty training set)
    codec: PoseCodec
    meta: dict[str, Any]


def load_checkpoint(path: str | Path, hand: HandGeometry) -> Checkpoint:
    """The model of ``path`` on ``hand``'s device, checked to be this hand's."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: DexSimple checkpoint is missing")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"{path}: not a readable checkpoint ({exc})") from exc
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not a DexSimple checkpoint (format {state.get('format') if isinstance(state, dict) else None!r})")
    if state["hand"] != hand.name or state["joint_names"] != list(hand.joint_names):
        raise ValueError(f"{path}: checkpoint of hand {state['hand']!r}, not {hand.name!r} (or other joints)")
    if not state.get("trained", True):
        return Checkpoint(None, PoseCodec(hand.lower, hand.upper), {k: v for k, v in state.items()})
    model = DexSimple(ModelSpec.from_dict(state["spec"]))
    model.load_state_dict(state["state_dict"])
    model.to(hand.device).eval()
    meta = {k: v for k, v in state.items() if k != "state_dict"}
    return Checkpoint(model, PoseCodec(hand.lower, hand.upper, float(state["pos_scale_m"])), meta)


def write_curves(history: list[dict[str, float]], csv_path: str | Path, png_path: str | Path, title: str,
                 columns: list[str] | None = None) -> None:
    """Training curves: every term per step as CSV, and a PNG (log scale, one line per term).
    ``columns``: the CSV's, ``step`` first (default: step, DexSimple's loss terms, loss)."""
    cols = list(columns) if columns else ["step", *TERMS, "loss"]
    with atomic_path(csv_path) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            w.writerows(history)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if not history:
        ax.text(0.5, 0.5, "no training data", ha="center", va="center", transform=ax.transAxes)
    steps = [r["step"] for r in history]
    for k in cols[1:]:
        vals = np.array([r[k] for r in history])
        if np.any(vals > 0):
            ax.plot(steps, np.maximum(vals, 1e-12), label=k, lw=1.2 if k == "loss" else 0.8)
    if history:
        ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss term (unweighted)")
    ax.set_title(title)
    if history:
        ax.legend(fontsize=7)
    write_figure_png(fig, png_path)
