"""Cross-engine labels (``simulate.require``, docs/simulate.md "Cross-engine labels") on real SAPIEN
and real MuJoCo: the scripted Inspire lifts of test_sapien_lift.py labelled by both engines, the
per-engine columns, ``success`` as the AND of the required engines, and a demonstration that one
engine rejects left out of the dataset.

The verdict asks for a rise of 0.44 m (no tolerance), between the two engines' rises of the lift
with the cylinder 1 cm further from the palm (root y 115 mm): SAPIEN 0.4355 m (``dropped``),
MuJoCo 0.4516 m (``ok``); the scripted lift rises 0.4451 / 0.4503 m (both ``ok``)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
from test_sapien_lift import cylinder, hand, scripted_lift  # noqa: F401 (fixture)

pytest.importorskip("mujoco")

from dexdata.generate.stage import _successful  # noqa: E402
from dexdata.physics import (  # noqa: E402
    ArticulationResult,
    LiftParams,
    Trajectory,
    deciding_engines,
    engines_of,
    simulate_lift_engines,
)
from dexdata.sim.schema import (  # noqa: E402
    ENGINE_LABELS_VERSION,
    LIFT_ENGINE_COLUMNS,
    articulation_results_table,
    lift_results_schema,
    results_table,
    with_engine_labels,
)

pytestmark = pytest.mark.physics
PARAMS = LiftParams(lift_height_m=0.44, lift_tolerance_m=0.0)
REQUIRE = ["sapien", "mujoco", "sapien"]  # given twice: each engine runs once
CASES = ("lift", "drop", "far_grip", "inside")


@pytest.fixture(scope="module")
def trajectories(hand) -> list[Trajectory]:
    obj = cylinder()
    inside = scripted_lift(hand, obj, axis_root_m=[0.0, 0.105, 0.0])  # palm through the cylinder axis
    return [scripted_lift(hand, obj), scripted_lift(hand, obj, open_at_lift_frame=8),
            scripted_lift(hand, obj, axis_root_m=[0.0, 0.115, 0.042]), Trajectory(inside.frames[16:], 15)]


@pytest.fixture(scope="module")
def labelled(hand, trajectories):
    engines = engines_of("sapien", REQUIRE)
    by_engine = simulate_lift_engines(hand.model_dir, trajectories, cylinder(), PARAMS, engines=engines)
    return by_engine, with_engine_labels(results_table(by_engine["sapien"]), "lift", by_engine,
                                         deciding_engines("sapien", REQUIRE))


def test_every_engine_labels_every_trajectory(labelled):
    by_engine, table = labelled
    assert list(by_engine) == ["sapien", "mujoco"]
    reasons = {e: [r.failure_reason for r in rs] for e, rs in by_engine.items()}
    assert reasons == {"sapien": ["ok", "dropped", "dropped", "penetration_at_start"],
                       "mujoco": ["ok", "dropped", "ok", "penetration_at_start"]}, reasons
    rows = table.to_pylist()
    assert [r["engines"] for r in rows] == [["sapien", "mujoco"]] * len(CASES)
    assert [r["engine_failure_reason"] for r in rows] == [list(p) for p in zip(*reasons.values())]
    assert [r["engine_success"] for r in rows] == [[a == "ok", b == "ok"] for a, b in zip(*reasons.values())]
    for i, r in enumerate(rows):
        for k, e in enumerate(("sapien", "mujoco")):
            res = by_engine[e][i]
            d = np.asarray(r["engine_object_displacement_world_m"][k])
            np.testing.assert_allclose(d, res.object_displacement_world_m)
            assert r["engine_lift_height_m"][k] == pytest.approx(res.lift_height_m, abs=1e-12) == d[2]
            assert r["engine_object_displacement_m"][k] == pytest.approx(np.linalg.norm(d))
    far = rows[CASES.index("far_grip")]
    assert far["engine_lift_height_m"][0] < 0.44 - 2e-3 and far["engine_lift_height_m"][1] > 0.44 + 5e-3


def test_success_is_the_and_and_the_other_columns_are_the_primarys(labelled):
    by_engine, table = labelled
    primary = results_table(by_engine["sapien"])
    assert table.column_names == primary.column_names + list(LIFT_ENGINE_COLUMNS)
    assert table.column("success").to_pylist() == [True, False, False, False]
    for name in primary.column_names:
        if name not in ("success", "wall_seconds"):
            assert str(table.column(name).to_pylist()) == str(primary.column(name).to_pylist()), name  # NaN too
    assert table.column("failure_reason").to_pylist()[2] == "dropped"  # the primary's, MuJoCo said ok
    assert table.schema.metadata[b"dexdata.schema_version"] == ENGINE_LABELS_VERSION.encode()
    assert "simulate.require" in table.schema.field("success").metadata[b"doc"].decode()
    # require [mujoco] with the primary sapien: only MuJoCo decides (SAPIEN's verdict is a label)
    only_mujoco = with_engine_labels(primary, "lift", by_engine, deciding_engines("sapien", ["mujoco"]))
    assert only_mujoco.column("success").to_pylist() == [True, False, True, False]
    # without require the primary table is the 1.0 layout, untouched
    assert primary.schema.equals(lift_results_schema(), check_metadata=True)
    assert deciding_engines("sapien", []) == ("sapien",) and engines_of("sapien", []) == ("sapien",)


def test_a_demonstration_one_engine_rejects_is_not_kept(labelled):
    _, table = labelled
    keys = {"object_id": ["cyl"] * len(CASES), "scale_m": [1.0] * len(CASES), "pose_id": [0] * len(CASES),
            "hand": ["inspire"] * len(CASES), "grasp_id": list(range(len(CASES)))}
    sim = pa.table({**keys, **{c: table.column(c) for c in table.column_names}})
    grasps = pa.table({**keys, "case": list(CASES)})
    trajs = pa.table({**keys, "frames": [[0.0]] * len(CASES)})
    rows, _, results = _successful(grasps, [trajs], [sim])
    assert [r["case"] for r in rows] == ["lift"]  # far_grip: MuJoCo ok, SAPIEN dropped -> not kept
    assert results[("cyl", 1.0, 0, "inspire", 2)]["engine_success"] == [False, True]


def test_engine_labels_do_not_depend_on_the_batch(hand, trajectories, labelled):
    by_engine, _ = labelled
    i = CASES.index("far_grip")
    alone = simulate_lift_engines(hand.model_dir, [trajectories[i]], cylinder(), PARAMS,
                                  engines=("mujoco", "sapien"))
    for e in ("sapien", "mujoco"):
        a, b = alone[e][0], by_engine[e][i]
        assert (a.failure_reason, a.lift_height_m) == (b.failure_reason, b.lift_height_m)
        np.testing.assert_array_equal(a.object_displacement_world_m, b.object_displacement_world_m)


def _opening(success: bool, opening: float) -> ArticulationResult:
    return ArticulationResult(
        success=success, failure_reason="ok" if success else "not_opened", object_name="art-drawer-0000",
        moving_link="drawer", joint_name="slide", joint_type="prismatic", joint_unit="m", opening=opening,
        opening_max=opening, required_opening=0.1, start_joint_value=0.0, final_joint_value=opening,
        key_frame_opening=opening, joint_values=np.array([0.0, opening]), contact_fingers=[], num_contact_fingers=0,
        contact_links=[], touched_fingers=[], touched_other_links=[], start_penetration_m=0.0,
        max_link_speed_m_s=0.1, num_frames=2, key_frame=1, sim_seconds=0.1, wall_seconds=0.01)


def test_articulation_engine_labels_hold_each_engines_opening():
    """The articulation table's engine columns (no engine run: the labels of two engines given)."""
    by_engine = {"sapien": [_opening(True, 0.12), _opening(True, 0.11)],
                 "other": [_opening(True, 0.105), _opening(False, 0.02)]}
    table = with_engine_labels(articulation_results_table(by_engine["sapien"]), "articulation", by_engine,
                               deciding_engines("sapien", ["sapien", "other"]))
    assert table.column_names[-4:] == ["engines", "engine_success", "engine_failure_reason", "engine_opening"]
    assert table.column("success").to_pylist() == [True, False]
    assert table.column("opening").to_pylist() == [0.12, 0.11]  # the primary's
    assert table.column("engine_opening").to_pylist() == [[0.12, 0.105], [0.11, 0.02]]
    assert table.column("engine_failure_reason").to_pylist()[1] == ["ok", "not_opened"]
    with pytest.raises(ValueError, match="different numbers of trajectories"):
        with_engine_labels(articulation_results_table(by_engine["sapien"]), "articulation",
                           {**by_engine, "other": by_engine["other"][:1]}, ["sapien"])


def _stage_inputs(tmp_path, hand, trajectories):
    """A trajectory shard of the scripted lifts and an object folder whose CoACD part is the cylinder
    (the stage's inputs as the trajectories and asset stages write them)."""
    import pyarrow.parquet as pq
    import trimesh

    from dexdata.motion import schema as traj_schema

    hand_dir = hand.model_dir.parent
    obj = tmp_path / "objects" / "cyl"
    (obj / "coacd").mkdir(parents=True)
    trimesh.creation.cylinder(radius=0.22, height=1.0, sections=24).export(obj / "coacd" / "part_000.obj")
    n = len(trajectories)
    width = trajectories[0].frames.shape[1]
    schema = traj_schema.trajectory_schema({hand_dir.name: [f"q{i}" for i in range(width)]},
                                           trajectories[0].frames.shape[0])
    table = pa.Table.from_pydict({
        "object_id": ["cyl"] * n, "scale_m": [0.1] * n, "pose_id": [0] * n, "hand": [hand_dir.name] * n,
        "grasp_id": list(range(n)), "task": ["lift"] * n, "object_pos_world_m": [[0.0, 0.0, 0.05]] * n,
        "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
        "frames": [t.frames.tolist() for t in trajectories], "key_frame": [t.key_frame for t in trajectories],
        "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n, "control_hz": [25.0] * n,
        "pregrasp_clear": [True] * n, "max_reach_penetration_m": [0.0] * n}, schema=schema)
    pq.write_table(table, tmp_path / "shard-0000.parquet")
    return hand_dir, tmp_path / "shard-0000.parquet", [obj]


def test_the_simulate_stage_writes_the_engine_labels_only_with_require(tmp_path, hand, trajectories, labelled):
    """simulate_shard (the simulate_lift and simulate_generated jobs) on a real shard: without
    require the 1.0 table; with it the same columns, the AND, the engine columns, schema 1.1 and
    each engine's counts in the summary; the labels are those of the batch above."""
    import json

    import pyarrow.parquet as pq

    from dexdata.sim.stage import combine_simulate_summaries, simulate_shard

    lifts = [t for t in trajectories if len(t.frames) == len(trajectories[0].frames)]  # lift, drop, far_grip
    hand_dir, shard, objects = _stage_inputs(tmp_path, hand, lifts)
    cfg = {"lift": {"lift_height_m": 0.44, "lift_tolerance_m": 0.0}, "rollout": {}}
    plain = simulate_shard(hand_dir, shard, objects, cfg, tmp_path / "plain.parquet", tmp_path / "plain.json")
    both = simulate_shard(hand_dir, shard, objects, cfg, tmp_path / "both.parquet", tmp_path / "both.json",
                          backend="sapien", require=REQUIRE)
    p, b = pq.read_table(tmp_path / "plain.parquet"), pq.read_table(tmp_path / "both.parquet")
    assert p.schema.metadata[b"dexdata.schema_version"] == b"1.0" and "engines" not in p.column_names
    assert b.schema.metadata[b"dexdata.schema_version"] == b"1.1"
    assert b.column_names == p.column_names + list(LIFT_ENGINE_COLUMNS)
    assert p.column("success").to_pylist() == [True, False, False]  # SAPIEN alone
    assert b.column("success").to_pylist() == [True, False, False]
    assert b.column("engine_success").to_pylist() == [[True, True], [False, False], [False, True]]
    assert b.column("engine_failure_reason").to_pylist() == labelled[1].column("engine_failure_reason").to_pylist()[:3]
    assert plain == {**json.loads((tmp_path / "plain.json").read_text())}
    assert both["success"] == 1 and both["engines"]["mujoco"]["success"] == 2 and "engines" not in plain
    assert both["required_engines"] == ["sapien", "mujoco"]
    combined = combine_simulate_summaries([tmp_path / "both.json"] * 2 + [tmp_path / "plain.json"], tmp_path / "s.json")
    agg = combined["lift"][hand_dir.name]
    assert agg["success"] == 3
    assert agg["engines"]["mujoco"] == {"success": 4, "failure_reasons": {"dropped": 2, "ok": 4}}
