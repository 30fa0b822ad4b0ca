"""ACT's temporal ensembling (Zhao et al. 2023, "Learning fine-grained bimanual manipulation with
low-cost hardware", section III-B): the policy is queried every step for a chunk of the next H
actions; the action executed at step t is the weighted mean of every chunk's prediction for t,

    a_t = sum_i w_i a_t^(i) / sum_i w_i,   w_i = exp(-m * i),

where i = 0 is the oldest prediction (the chunk queried at t - H + 1 or at the episode's start)
and m (``decay``) how fast newer predictions are let in (ACT's default 0.01). Batched over
environments; every environment is queried every step (they share the step counter).
"""

from __future__ import annotations

import numpy as np


class TemporalEnsembler:
    """Keeps the chunks of the last H steps for ``num_envs`` environments of ``num_dof`` actions."""

    def __init__(self, num_envs: int, horizon: int, num_dof: int, decay: float = 0.01):
        if horizon < 1 or decay < 0:
            raise ValueError(f"temporal ensembling needs horizon >= 1 and decay >= 0 (got {horizon}, {decay})")
        self.horizon, self.decay = horizon, decay
        # chunks[j] is the chunk queried j steps before the current one, (num_envs, H, D)
        self._chunks = np.zeros((horizon, num_envs, horizon, num_dof))
        self._count = 0  # chunks received so far (at most H are kept)

    def reset(self) -> None:
        self._count = 0

    def step(self, chunk: np.ndarray) -> np.ndarray:
        """Add this step's chunk (num_envs, H, D); return the actions to execute now (num_envs, D)."""
        chunk = np.asarray(chunk, dtype=np.float64)
        if chunk.shape != self._chunks.shape[1:]:
            raise ValueError(f"chunk of shape {chunk.shape}, expected {self._chunks.shape[1:]}")
        self._chunks = np.roll(self._chunks, 1, axis=0)
        self._chunks[0] = chunk
        self._count = min(self._count + 1, self.horizon)
        n = self._count
        # the chunk queried j steps ago predicts the current step at its index j; oldest first
        ages = np.arange(n - 1, -1, -1)
        preds = self._chunks[ages, :, ages]  # (n, num_envs, D), oldest first
        w = np.exp(-self.decay * np.arange(n))
        return np.tensordot(w / w.sum(), preds, axes=1)
