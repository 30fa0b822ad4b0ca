"""dexdata.policy.data: observation tables -> training steps, chunk targets, subsets."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from dexdata.errors import ReleaseError
from dexdata.policy.data import (check_release_has, chunk_targets, demo_subset, fit_normaliser, observation_set,
                                 read_observations)

from _policy_obs import NUM_DOF, NUM_POINTS, observation_table, write_observations


def test_chunk_targets_pad_with_the_last_action_and_mask_it():
    qpos = np.arange(4, dtype=np.float32)[:, None] * np.ones((1, 2), np.float32)
    action = qpos + 1
    delta, mask = chunk_targets(qpos, action, 3)
    assert delta.shape == (4, 3, 2)
    np.testing.assert_array_equal(delta[0, :, 0], [1, 2, 3])  # actions 1, 2, 3 from qpos 0
    np.testing.assert_array_equal(delta[3, :, 0], [1, 1, 1])  # past the end: the last action (4) again
    np.testing.assert_array_equal(mask[2], [True, True, False])
    np.testing.assert_array_equal(mask[3], [True, False, False])


def test_subsets_are_nested_seeded_and_at_least_one():
    ids = [f"d{i:03d}" for i in range(200)]
    small, mid, full = (demo_subset(ids, f, 7) for f in (0.01, 0.1, 1.0))
    assert (len(small), len(mid), len(full)) == (2, 20, 200)
    assert set(small) <= set(mid) <= set(full)
    assert demo_subset(ids, 0.1, 7) == mid and demo_subset(ids, 0.1, 8) != mid
    assert len(demo_subset(ids[:5], 0.01, 7)) == 1
    with pytest.raises(ValueError, match="not in"):
        demo_subset(ids, 0.0, 7)


def test_observation_set_from_a_parquet_file(tmp_path):
    path = write_observations(tmp_path / "obs.parquet", demos=6, steps=12)
    data = observation_set(read_observations(path), horizon=5, fraction=0.5, seed=0, path=path)
    assert len(data.demo_ids) == 3 and data.total_demos == 6
    assert data.points_centred_m.shape == (36, NUM_POINTS, 3) and data.delta.shape == (36, 5, NUM_DOF)
    np.testing.assert_allclose(data.points_centred_m.mean(1).numpy(), 0, atol=1e-6)
    norm = fit_normaliser(data)
    assert norm.state_std.shape == (NUM_DOF,) and (norm.delta_std > 0).all()


def test_bad_observation_tables_name_the_file(tmp_path):
    bad = tmp_path / "bad.parquet"
    pq.write_table(observation_table().drop_columns(["action"]), bad)
    with pytest.raises(ValueError, match=r"bad\.parquet: not an observation table \(missing columns \['action'\]\)"):
        read_observations(bad)
    with pytest.raises(FileNotFoundError, match="missing.parquet: observation table is missing"):
        read_observations(tmp_path / "missing.parquet")
    path = write_observations(tmp_path / "test.parquet", split="test_unseen")
    with pytest.raises(ValueError, match="no 'train' demonstrations"):
        observation_set(read_observations(path), 5, 1.0, 0, path)


def test_a_release_without_the_task_or_hand_is_a_clear_error(tmp_path):
    rel = tmp_path / "rel"
    (rel / "meta").mkdir(parents=True)
    (rel / "meta" / "info.json").write_text(json.dumps({"counts": {"by_task_hand": {"lift/inspire": 4}}}))
    assert check_release_has(rel, "lift", "inspire") == 4
    with pytest.raises(ReleaseError,
                       match=r"no articulation demonstrations of hand 'inspire' .*holds: lift/inspire \(4\)"):
        check_release_has(rel, "articulation", "inspire")
    with pytest.raises(ReleaseError, match="no lift demonstrations of hand 'shadow'"):
        check_release_has(rel, "lift", "shadow")
