"""Joint-angle entropy."""

from __future__ import annotations

import numpy as np
import pytest

from dexdata.metrics.entropy import COARSE_BINS, ENTROPY_BINS, entropy_summary, joint_entropies, joint_entropy


def test_uniform_samples_reach_log_bins():
    rng = np.random.default_rng(0)
    v = rng.uniform(-0.5, 1.5, size=200_000)
    assert joint_entropy(v, -0.5, 1.5, COARSE_BINS) == pytest.approx(np.log(100), abs=2e-3)
    # 10000 bins with 200k samples: close to, but below, log(10000)
    h = joint_entropy(v, -0.5, 1.5, ENTROPY_BINS)
    assert np.log(ENTROPY_BINS) - 0.05 < h < np.log(ENTROPY_BINS)


def test_constant_joint_has_zero_entropy():
    assert joint_entropy(np.full(1000, 0.3), 0.0, 1.0) == 0.0
    assert joint_entropy(np.full(10, 0.3), 0.3, 0.3) == 0.0  # zero-width range
    assert joint_entropy(np.zeros(0), 0.0, 1.0) == 0.0


def test_values_outside_the_range_go_to_the_edge_bins():
    v = np.array([-5.0, -0.1, 0.0, 1.0, 1.1, 7.0])
    # -5, -0.1, 0 -> first bin ; 1.0, 1.1, 7 -> last bin: two equally likely bins
    assert joint_entropy(v, 0.0, 1.0, 100) == pytest.approx(np.log(2))


def test_two_point_distribution_and_summary():
    q = np.stack([np.r_[np.zeros(50), np.ones(50) * 0.999], np.full(100, 0.5)], axis=1)
    h = joint_entropies(q, np.zeros(2), np.ones(2), 100)
    assert h == pytest.approx([np.log(2), 0.0])
    mean, std = entropy_summary(q, np.zeros(2), np.ones(2), 100)
    assert mean == pytest.approx(np.log(2) / 2) and std == pytest.approx(np.log(2) / 2)


def test_errors():
    with pytest.raises(ValueError, match="NaN"):
        joint_entropy(np.array([0.1, np.nan]), 0.0, 1.0)
    with pytest.raises(ValueError, match="expected"):
        joint_entropies(np.zeros((4, 3)), np.zeros(2), np.ones(2))
