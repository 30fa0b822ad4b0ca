"""Point counts, inverse-frequency condition points, per-object allocation."""

from __future__ import annotations

import numpy as np
import pytest

from dexdata.debias.frequency import (
    allocate_proposals, counts_by_object, inverse_frequency_probabilities, point_counts, point_counts_table,
    sample_condition_points,
)
from dexdata.errors import ConfigError, DexdataError


def test_point_counts_histogram_and_range_check():
    assert point_counts([0, 2, 2, 4], 5).tolist() == [1, 0, 2, 0, 1]
    assert point_counts([], 3).tolist() == [0, 0, 0]
    with pytest.raises(DexdataError, match="object 'a': point index 5 outside"):
        point_counts([1, 5], 5, "object 'a'")


def test_point_counts_table_covers_every_object():
    t = point_counts_table({"b": np.array([1, 1, 0])}, {"a": 4, "b": 3})
    assert t.column("object_id").to_pylist() == ["a", "b"]
    assert t.column("num_successes").to_pylist() == [0, 3]
    assert t.column("num_points_associated").to_pylist() == [0, 2]
    assert counts_by_object(t)["b"].tolist() == [1, 2, 0]
    with pytest.raises(DexdataError, match="unknown object"):
        point_counts_table({"z": np.array([0])}, {"a": 4})


def test_inverse_frequency_probabilities_on_a_known_histogram():
    p = inverse_frequency_probabilities(np.array([0, 1, 3, 9]), point_smoothing=1.0)
    w = np.array([1, 1 / 2, 1 / 4, 1 / 10])
    np.testing.assert_allclose(p, w / w.sum())
    # smoothing: unseen points keep a finite weight, and a larger constant flattens the weights
    flat = inverse_frequency_probabilities(np.array([0, 9]), point_smoothing=100.0)
    assert 0.5 < flat[0] < 0.55
    with pytest.raises(ConfigError, match="point_smoothing"):
        inverse_frequency_probabilities(np.array([0, 1]), point_smoothing=0.0)
    with pytest.raises(DexdataError, match="non-negative"):
        inverse_frequency_probabilities(np.array([0, -1]))


def test_never_seen_points_are_drawn_much_more_often_than_frequent_ones():
    counts = np.zeros(100, np.int64)
    counts[:10] = 99  # ten frequent points
    draws = sample_condition_points(counts, 50_000, np.random.default_rng(0))
    freq = np.bincount(draws, minlength=100)
    rare_per_point = freq[10:].mean()
    frequent_per_point = freq[:10].mean()
    assert rare_per_point / frequent_per_point > 50  # expected ratio 100
    assert abs(rare_per_point / frequent_per_point - 100) < 30


def test_sampling_is_deterministic_and_respects_the_candidate_mask():
    counts = np.array([5, 0, 0, 2, 7])
    a = sample_condition_points(counts, 200, np.random.default_rng(7))
    b = sample_condition_points(counts, 200, np.random.default_rng(7))
    assert a.tolist() == b.tolist()
    mask = np.array([True, False, True, True, False])
    drawn = sample_condition_points(counts, 500, np.random.default_rng(1), candidates=mask)
    assert set(drawn.tolist()) <= {0, 2, 3}
    # an empty mask means every point
    p = inverse_frequency_probabilities(counts, candidates=np.zeros(5, bool))
    assert (p > 0).all()
    assert sample_condition_points(counts, 0, np.random.default_rng(0)).shape == (0,)


def test_allocation_sums_to_the_total_and_favours_hard_objects():
    successes = {"easy": 90, "medium": 9, "hard": 0, "harder": 0}
    alloc = allocate_proposals(successes, 1000)
    assert sum(alloc.values()) == 1000
    assert alloc["hard"] == alloc["harder"] > alloc["medium"] > alloc["easy"] >= 1
    # inversely proportional beyond the floor: weights 1/91, 1/10, 1, 1
    w = np.array([1 / 91, 1 / 10, 1, 1])
    expect = 1 + (1000 - 4) * w / w.sum()  # floor 1 each, the rest by weight
    got = np.array([alloc[k] for k in ("easy", "medium", "hard", "harder")])
    assert np.all(np.abs(got - expect) <= 1)
    assert list(alloc) == sorted(successes)


@pytest.mark.parametrize("total", [0, 1, 3, 7, 10, 101])
def test_allocation_floor_and_exact_sums(total):
    successes = {f"o{i}": s for i, s in enumerate([0, 5, 5, 50, 1000])}
    alloc = allocate_proposals(successes, total, min_per_object=2)
    assert sum(alloc.values()) == total
    if total >= 10:
        assert min(alloc.values()) >= 2
    if total < 5:  # not enough for everyone: the hardest first
        assert alloc["o0"] == max(alloc.values()) and alloc["o4"] == 0
    assert alloc == allocate_proposals(dict(reversed(list(successes.items()))), total, min_per_object=2)


def test_allocation_ties_go_to_the_smaller_id_and_bad_input_is_rejected():
    assert allocate_proposals({"b": 0, "a": 0, "c": 0}, 5, min_per_object=0) == {"a": 2, "b": 2, "c": 1}
    assert allocate_proposals({}, 0) == {}
    with pytest.raises(DexdataError, match="no objects"):
        allocate_proposals({}, 3)
    with pytest.raises(ConfigError, match="total"):
        allocate_proposals({"a": 1}, -1)
    with pytest.raises(ConfigError, match="object_smoothing"):
        allocate_proposals({"a": 1}, 3, object_smoothing=-1.0)
