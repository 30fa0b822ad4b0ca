"""Training sets of the benchmark policies: the observation table of a release -> tensors.

The observation table (:func:`dexdata.envs.replay.observation_table`, one row per control step of
a demonstration: ``demo_id``, ``step``, ``object_id``, ``split``, ``qpos`` (N_DOF),
``object_points_world_m`` (P, 3), ``action`` (N_DOF), ``success``) is what the policy sees in the
environment and what it should do; only the demonstrations whose replay succeeded are learnt
from. Per step the policy input is

- the object cloud centred at its centroid (``points_centred_m`` (P, 3), world axes) and the
  centroid itself (``centroid_world_m`` (3,));
- the joint state ``qpos`` (N_DOF: root x, y, z, rx, ry, rz, then the actuated joints, the
  release's frame layout);

and the target is the chunk of the next ``horizon`` actions as offsets from the current ``qpos``
(``delta = action[t + k] - qpos[t]``, k = 0 .. horizon - 1), padded past the demonstration's end
with its last action and masked out of the loss (ACT's ``is_pad``). State, centroid and offsets
are standardised with the training set's per-dimension mean and std (:class:`Normaliser`,
stored in every checkpoint), as ACT does.

Demonstration subsets (the data-scaling curve) are prefixes of one seeded permutation of the
training demonstrations, so the 1% set is inside the 10% set, which is inside the whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch

from dexdata.errors import ReleaseError
from dexdata.io import read_parquet
from dexdata.release.verify import release_info
from dexdata.seeding import make_rng

OBS_COLUMNS = ("demo_id", "step", "object_id", "split", "qpos", "object_points_world_m", "action", "success")
STD_FLOOR = 1e-3  # a dimension that never moves in the data is scaled by this, not by ~0


def check_release_has(release: str | Path, task: str, hand: str) -> int:
    """The number of demonstrations of ``task`` / ``hand`` in the release (its ``meta/info.json``
    counts); a ReleaseError naming the release and what it holds when there are none."""
    info = release_info(release)
    counts = info.get("counts", {}).get("by_task_hand", {})
    n = int(counts.get(f"{task}/{hand}", 0))
    if n == 0:
        held = ", ".join(f"{k} ({v})" for k, v in sorted(counts.items())) or "none"
        raise ReleaseError(f"{release}: no {task} demonstrations of hand {hand!r} in this release "
                           f"(it holds: {held})")
    return n


def _matrix(col: pa.ChunkedArray | pa.Array, width: int | None, path: Path, name: str) -> np.ndarray:
    """A (fixed-size) list column of floats -> (rows, width) float32."""
    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    flat = col.flatten().to_numpy(zero_copy_only=False).astype(np.float32)
    rows = len(col)
    if rows and (width is None):
        width = flat.size // rows
    if rows and flat.size != rows * width:
        raise ValueError(f"{path}: column {name!r} has rows of unequal width")
    return flat.reshape(rows, width or 0)


@dataclass
class Normaliser:
    """Per-dimension mean and std of the state (N_DOF), centroid (3) and action offsets (N_DOF)."""

    state_mean: np.ndarray
    state_std: np.ndarray
    centroid_mean: np.ndarray
    centroid_std: np.ndarray
    delta_mean: np.ndarray
    delta_std: np.ndarray

    @staticmethod
    def fit(qpos: np.ndarray, centroid: np.ndarray, delta: np.ndarray, mask: np.ndarray) -> "Normaliser":
        """From the training steps: ``qpos`` (M, D), ``centroid`` (M, 3), ``delta`` (M, H, D) with
        ``mask`` (M, H) True on real (not padded) actions."""
        d = delta[mask]
        return Normaliser(qpos.mean(0), np.maximum(qpos.std(0), STD_FLOOR), centroid.mean(0),
                          np.maximum(centroid.std(0), STD_FLOOR), d.mean(0), np.maximum(d.std(0), STD_FLOOR))

    def to_dict(self) -> dict:
        return {k: np.asarray(v, np.float64).tolist() for k, v in self.__dict__.items()}

    @staticmethod
    def from_dict(d: dict) -> "Normaliser":
        return Normaliser(**{k: np.asarray(v, np.float32) for k, v in d.items()})

    def tensors(self, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(np.asarray(v, np.float32), device=device) for k, v in self.__dict__.items()}


@dataclass
class ObservationSet:
    """Training steps of one task and hand (M steps of the chosen demonstrations)."""

    points_centred_m: torch.Tensor  # (M, P, 3)
    centroid_world_m: torch.Tensor  # (M, 3)
    qpos: torch.Tensor  # (M, D)
    delta: torch.Tensor  # (M, H, D) action[t + k] - qpos[t]
    mask: torch.Tensor  # (M, H) bool, False on padding
    demo_ids: list[str]  # the demonstrations used
    total_demos: int  # training demonstrations in the table whose replay succeeded (before the subset)

    def __len__(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def num_dof(self) -> int:
        return int(self.qpos.shape[1])


def read_observations(path: str | Path) -> pa.Table:
    """The observation table at ``path``, its columns checked (ValueError naming the file)."""
    path = Path(path)
    table = read_parquet(path, "observation table is missing (`python -m dexdata.policy observations` writes it)")
    missing = [c for c in OBS_COLUMNS if c not in table.column_names]
    if missing:
        raise ValueError(f"{path}: not an observation table (missing columns {missing})")
    return table


def centre_cloud(points_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., P, 3) world cloud -> (centred cloud (..., P, 3), centroid (..., 3))."""
    centroid = points_world_m.mean(-2)
    return points_world_m - centroid[..., None, :], centroid


def demo_subset(demo_ids: list[str], fraction: float, seed: int) -> list[str]:
    """The first ``ceil(fraction * n)`` (at least 1) of a seeded permutation of the sorted ids."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"demonstration fraction {fraction} is not in (0, 1]")
    ids = sorted(demo_ids)
    order = make_rng(seed, "policy.subset").permutation(len(ids))
    k = max(1, math.ceil(fraction * len(ids) - 1e-9))
    return sorted(ids[i] for i in order[:k])


def chunk_targets(qpos: np.ndarray, action: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """One demonstration's steps (T, D) -> offsets (T, H, D) of the next ``horizon`` actions from
    each step's qpos, padded with the last action, and the mask (T, H) of real actions."""
    t_len = len(action)
    idx = np.arange(t_len)[:, None] + np.arange(horizon)[None, :]
    mask = idx < t_len
    chunk = action[np.minimum(idx, t_len - 1)]
    return chunk - qpos[:, None, :], mask


def observation_set(table: pa.Table, horizon: int, fraction: float, seed: int, path: str | Path = "",
                    split: str = "train") -> ObservationSet:
    """The training steps of ``split``'s demonstrations whose replay in the env succeeded (a
    ``fraction`` of them, :func:`demo_subset`)."""
    path = Path(path) if path else Path("<observation table>")
    if horizon < 1:
        raise ValueError(f"action horizon {horizon} < 1")
    split_col = np.asarray(table.column("split").to_pylist())
    table = table.filter(pa.array(split_col == split))
    if not table.num_rows:
        raise ValueError(f"{path}: no {split!r} demonstrations in the observation table")
    replayed = sorted(set(table.column("demo_id").to_pylist()))
    table = table.filter(table.column("success"))
    all_ids = sorted(set(table.column("demo_id").to_pylist()))
    if not all_ids:
        raise ValueError(f"{path}: none of the {len(replayed)} {split!r} demonstrations succeeded when replayed "
                         "in the env: nothing to learn from")
    chosen = demo_subset(all_ids, fraction, seed)
    ids = np.asarray(table.column("demo_id").to_pylist())
    steps = np.asarray(table.column("step").to_pylist())
    qpos_all = _matrix(table.column("qpos"), None, path, "qpos")
    act_all = _matrix(table.column("action"), qpos_all.shape[1], path, "action")
    pts_col = table.column("object_points_world_m").combine_chunks()
    num_points = len(pts_col.flatten()) // max(len(pts_col), 1)
    pts_all = _matrix(pts_col.flatten(), 3, path, "object_points_world_m").reshape(len(pts_col), num_points, 3)
    pts, cen, qs, ds, ms = [], [], [], [], []
    for d in chosen:
        rows = np.flatnonzero(ids == d)
        rows = rows[np.argsort(steps[rows], kind="stable")]
        if not np.array_equal(steps[rows], np.arange(len(rows))):
            raise ValueError(f"{path}: demonstration {d!r} has steps {steps[rows].tolist()[:8]}..., "
                             f"not 0..{len(rows) - 1}")
        delta, mask = chunk_targets(qpos_all[rows], act_all[rows], horizon)
        centred, centroid = centre_cloud(pts_all[rows])
        pts.append(centred)
        cen.append(centroid)
        qs.append(qpos_all[rows])
        ds.append(delta)
        ms.append(mask)
    return ObservationSet(torch.from_numpy(np.concatenate(pts)), torch.from_numpy(np.concatenate(cen)),
                          torch.from_numpy(np.concatenate(qs)), torch.from_numpy(np.concatenate(ds)),
                          torch.from_numpy(np.concatenate(ms)), chosen, len(all_ids))


def fit_normaliser(data: ObservationSet) -> Normaliser:
    return Normaliser.fit(data.qpos.numpy(), data.centroid_world_m.numpy(), data.delta.numpy(), data.mask.numpy())
