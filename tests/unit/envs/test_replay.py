"""``dexdata.envs.replay.observation_table`` on the small real release of ``tests/_small_release.py``
(the session fixture ``lift_release``): every test_unseen demonstration replayed in
DexLift-inspire-v1 (real SAPIEN physics, real ray casts)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from _small_release import DEMOS
from dexdata.envs import observation_schema, observation_table
from dexdata.release.schema import trajectory_frames

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def built(lift_release):
    return lift_release


def test_observation_table_replays_every_demonstration(built, tmp_path):
    table = observation_table(built["release"], "lift", "inspire", "test_unseen", num_points=64, seed=0)
    assert table.schema.equals(observation_schema("lift", 12, 64))
    rows = pq.read_table(next((built["release"] / "data" / "lift" / "inspire").glob("part-*.parquet")))
    test_rows = rows.filter(pa.compute.equal(rows.column("split"), "test"))
    assert test_rows.num_rows == 1 and test_rows.column("object_id")[0].as_py() == DEMOS[2][0]
    frames = trajectory_frames(test_rows)[0]
    horizon = len(frames) + 13
    assert table.num_rows == horizon
    assert table.column("step").to_pylist() == list(range(horizon))
    assert set(table.column("demo_id").to_pylist()) == {test_rows.column("demo_id")[0].as_py()}
    assert set(table.column("split").to_pylist()) == {"test_unseen"}
    actions = np.asarray(table.column("action").to_pylist(), np.float32)
    np.testing.assert_array_equal(actions[:len(frames)], frames)
    np.testing.assert_array_equal(actions[len(frames):], np.repeat(frames[-1:], 13, axis=0))
    qpos = np.asarray(table.column("qpos").to_pylist(), np.float32)
    np.testing.assert_allclose(qpos[0], frames[0], atol=1e-6)  # step 0: the state after the reset
    # the hand follows its targets: the root lags the lift by millimetres
    np.testing.assert_allclose(qpos[-1, :3], frames[-1, :3], atol=5e-3)
    points = np.asarray(table.column("object_points_world_m").to_pylist(), np.float32)
    assert points.shape == (horizon, 64, 3)
    assert points[0, :, 2].min() > -1e-3 and points[-1, :, 2].min() > 0.3  # on the table, then lifted
    assert table.column("success").to_pylist() == [True] * horizon  # the filter accepted it: so does the replay
    step_success = table.column("step_success").to_pylist()
    assert not step_success[0] and step_success[-1]
    path = tmp_path / "obs.parquet"
    pq.write_table(table, path)
    assert pq.read_table(path).equals(table)
