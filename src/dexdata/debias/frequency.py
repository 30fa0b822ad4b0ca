"""Associated-point frequencies, inverse-frequency condition points, and per-object allocation.

Condition points (Dex1B: "sample new actions inversely proportional to this probability"): for an
object with N points whose point i is the associated point of ``c_i`` existing successes, point i
is drawn with probability

    p_i = w_i / sum_j w_j,   w_i = 1 / (c_i + point_smoothing)

over the candidate points (all points, or a mask such as "not touching the table"). The smoothing
constant (default 1, a Laplace-style pseudo-count) gives never-seen points the finite weight
``1 / point_smoothing``; a point seen k times weighs ``(1 + k)`` times less than an unseen one.

Allocation (Dex1B: "sample more actions for the more challenging ones"): object o with ``s_o``
successes gets weight ``1 / (s_o + object_smoothing)``; every object first gets the floor
``min(min_per_object, total // num_objects)`` proposals, and the rest are split in proportion to
the weights by the largest-remainder method (Hamilton): integer parts first, then one more each to
the largest fractional parts, ties to the larger weight (fewer successes), then to the smaller
object id. The result sums exactly to the total and needs no random numbers.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import pyarrow as pa

from dexdata.debias import schema
from dexdata.errors import ConfigError, DexdataError

POINT_SMOOTHING = 1.0
OBJECT_SMOOTHING = 1.0
MIN_PROPOSALS_PER_OBJECT = 1


def point_counts(indices: np.ndarray, num_points: int, where: str = "") -> np.ndarray:
    """(N,) int64 histogram of associated point indices (M,) over an object's N points.

    Raises DexdataError naming ``where`` when an index is outside [0, N).
    """
    idx = np.asarray(indices, np.int64).reshape(-1)
    if len(idx) and (idx.min() < 0 or idx.max() >= num_points):
        bad = int(idx[(idx < 0) | (idx >= num_points)][0])
        raise DexdataError(f"{where + ': ' if where else ''}point index {bad} outside the cloud's {num_points} points")
    return np.bincount(idx, minlength=int(num_points)).astype(np.int64)


def point_counts_table(indices_by_object: Mapping[str, np.ndarray], num_points: Mapping[str, int]) -> pa.Table:
    """:data:`schema.POINT_COUNTS` rows for every object of ``num_points`` (sorted by id).

    ``indices_by_object``: object id -> associated point indices of its successes; objects of
    ``num_points`` without successes get all-zero counts. An id of ``indices_by_object`` missing
    from ``num_points`` is an error (DexdataError).
    """
    unknown = sorted(set(indices_by_object) - set(num_points))
    if unknown:
        raise DexdataError(f"associated points of unknown object(s) {unknown[:5]} (not among the "
                           f"{len(num_points)} objects given)")
    rows = []
    for oid in sorted(num_points):
        idx = np.asarray(indices_by_object.get(oid, np.zeros(0, np.int64)), np.int64)
        c = point_counts(idx, int(num_points[oid]), f"object {oid!r}")
        rows.append({"object_id": oid, "num_points": int(num_points[oid]), "num_successes": int(len(idx)),
                     "num_points_associated": int((c > 0).sum()), "counts": c.tolist()})
    return schema.to_table(rows, schema.POINT_COUNTS)


def counts_by_object(table: pa.Table) -> dict[str, np.ndarray]:
    """object id -> (N,) counts, from a :data:`schema.POINT_COUNTS` table."""
    return {o: np.asarray(c, np.int64) for o, c in zip(table.column("object_id").to_pylist(),
                                                        table.column("counts").to_pylist())}


def _check_smoothing(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ConfigError(f"{name}: expected a positive number (unseen points/objects need a finite weight), "
                          f"got {value!r}")
    return v


def inverse_frequency_probabilities(counts: np.ndarray, point_smoothing: float = POINT_SMOOTHING,
                                    candidates: np.ndarray | None = None) -> np.ndarray:
    """(N,) probabilities ``p_i ~ 1 / (c_i + point_smoothing)`` over the ``candidates`` mask (N,).

    Points outside the mask get 0. An all-false (or absent) mask means every point. Raises
    ConfigError for a non-positive smoothing and DexdataError for negative counts.
    """
    c = np.asarray(counts, np.float64).reshape(-1)
    if len(c) == 0:
        raise DexdataError("inverse-frequency sampling over an empty point cloud")
    if (c < 0).any() or not np.all(np.isfinite(c)):
        raise DexdataError("point counts must be finite and non-negative")
    w = 1.0 / (c + _check_smoothing(point_smoothing, "point_smoothing"))
    if candidates is not None:
        mask = np.asarray(candidates, bool).reshape(-1)
        if mask.shape != c.shape:
            raise DexdataError(f"candidate mask has {mask.shape[0]} entries for {len(c)} points")
        if mask.any():
            w = np.where(mask, w, 0.0)
    return w / w.sum()


def sample_condition_points(counts: np.ndarray, num: int, rng: np.random.Generator,
                            point_smoothing: float = POINT_SMOOTHING,
                            candidates: np.ndarray | None = None) -> np.ndarray:
    """(num,) int64 point indices drawn with replacement by :func:`inverse_frequency_probabilities`.

    Deterministic for a given ``rng`` state (one ``rng.choice`` call).
    """
    p = inverse_frequency_probabilities(counts, point_smoothing, candidates)
    if int(num) < 0:
        raise ConfigError(f"number of condition points must be >= 0, got {num}")
    if int(num) == 0:
        return np.zeros(0, np.int64)
    return rng.choice(len(p), size=int(num), replace=True, p=p).astype(np.int64)


def allocate_proposals(successes: Mapping[str, int], total: int, object_smoothing: float = OBJECT_SMOOTHING,
                       min_per_object: int = MIN_PROPOSALS_PER_OBJECT) -> dict[str, int]:
    """Proposals per object (sorted by id), summing exactly to ``total`` (rule in the module doc).

    Args:
        successes: object id -> number of existing successes (every object that may get proposals,
            including those with 0).
        total: proposals to hand out (>= 0).
        object_smoothing: pseudo-count of the inverse weights (> 0).
        min_per_object: the floor each object gets first (lowered to ``total // num_objects`` when
            the total cannot give every object that many).
    """
    if isinstance(total, bool) or int(total) != total or int(total) < 0:
        raise ConfigError(f"total proposals: expected an integer >= 0, got {total!r}")
    if int(min_per_object) < 0:
        raise ConfigError(f"min_per_object: expected an integer >= 0, got {min_per_object!r}")
    total = int(total)
    ids = sorted(successes)
    if not ids:
        if total:
            raise DexdataError(f"cannot allocate {total} proposals: no objects")
        return {}
    s = np.array([successes[o] for o in ids], np.float64)
    if (s < 0).any() or not np.all(np.isfinite(s)):
        raise DexdataError("success counts must be finite and non-negative")
    w = 1.0 / (s + _check_smoothing(object_smoothing, "object_smoothing"))
    floor = min(int(min_per_object), total // len(ids))
    rest = total - floor * len(ids)
    quota = rest * w / w.sum()
    base = np.floor(quota).astype(np.int64)
    frac = quota - base
    left = rest - int(base.sum())
    # largest fractional part first; ties: larger weight, then smaller id (the position in ids)
    order = sorted(range(len(ids)), key=lambda i: (-round(frac[i], 12), -w[i], i))
    for i in order[:left]:
        base[i] += 1
    return {o: floor + int(b) for o, b in zip(ids, base)}
