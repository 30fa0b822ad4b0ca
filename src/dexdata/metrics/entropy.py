"""Joint-angle entropy (diversity; the DexGraspNet benchmark's H mean / H std).

Per actuated joint, the values of all grasps are binned over the joint's range [lower, upper]
into ``bins`` equal bins (``ENTROPY_BINS`` = 10000, the UGG implementation's value quoted in the
Dex1B footnote, and ``COARSE_BINS`` = 100), the bin counts are normalised to a distribution p and
the entropy ``H = -sum p log p`` is taken in **nats** (natural log; 0 log 0 = 0). Values outside
the range (joint-limit violations) are clipped into the first/last bin; NaNs are an error. A joint
with a zero-width range puts every value in one bin (H = 0). H mean and H std are the mean and the
population standard deviation (ddof = 0) over joints. The maximum is log(bins): 9.21 nats for
10000 bins, 4.61 for 100.
"""

from __future__ import annotations

import numpy as np

ENTROPY_BINS = 10000
COARSE_BINS = 100


def joint_entropy(values: np.ndarray, lower: float, upper: float, bins: int = ENTROPY_BINS) -> float:
    """Entropy [nats] of one joint's values (M,) binned over [lower, upper]."""
    v = np.asarray(values, np.float64).reshape(-1)
    if len(v) == 0:
        return 0.0
    if np.isnan(v).any():
        raise ValueError("joint values contain NaN")
    span = float(upper) - float(lower)
    if span <= 0.0:
        return 0.0
    idx = np.clip(np.floor((v - lower) / span * bins).astype(np.int64), 0, bins - 1)
    counts = np.bincount(idx, minlength=bins).astype(np.float64)
    p = counts[counts > 0] / len(v)
    return float(-(p * np.log(p)).sum())


def joint_entropies(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, bins: int = ENTROPY_BINS) -> np.ndarray:
    """(J,) entropies [nats] of joint values q (M, J) with limits (J,)."""
    q = np.asarray(q, np.float64)
    if q.ndim != 2 or q.shape[1] != len(lower) or len(lower) != len(upper):
        raise ValueError(f"expected (M, {len(lower)}) joint values, got {q.shape}")
    return np.array([joint_entropy(q[:, j], lower[j], upper[j], bins) for j in range(q.shape[1])])


def entropy_summary(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, bins: int = ENTROPY_BINS) -> tuple[float, float]:
    """(H mean, H std) over joints [nats]."""
    h = joint_entropies(q, lower, upper, bins)
    if len(h) == 0:
        return 0.0, 0.0
    return float(h.mean()), float(h.std())
