"""The lift task on the SAPIEN backend (:mod:`dexdata.physics.sapien.rollout`): real SAPIEN physics,
the Inspire hand.

Scripted lift (how it was found): a standing cylinder (radius 22 mm, height 10 cm, 0.1 kg) on the
table; the Inspire hand with its palm vertical, facing the cylinder along world +y, fingers
pointing along world +x and the thumb up (root x axis -> world z, y -> world x, z -> world y; this
avoids the gimbal lock of the intrinsic x-y-z root angles at ry = +-90 deg). 64 frames: 16 frames
approaching 5 cm along the palm normal with the hand open, 16 frames closing every actuated joint
linearly to its closed limit (``closing_direction``), 32 frames lifting 0.45 m. The cylinder axis
position in the hand's root frame was found by a grid search over x in {-10, 0, 10} mm, y in
{90, 100, 110, 120} mm, z in {35, 40, 45, 50} mm: every point with y in {100, 110} mm, x <= 0 and
any z lifted (x = +10 mm puts the pinky into the table); the test uses the middle (0, 105, 42) mm,
which also lifts with the cylinder moved +-4 mm in x and y (all nine shifts). It ends ~0.445 m up
with 5-7 finger links on the cylinder.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import torch
import trimesh

from dexdata.hands.derived import closing_direction
from dexdata.hands.kinematics import floating_root_values
from dexdata.physics import (
    FAILURE_REASONS, LiftParams, RolloutObservation, RolloutParams, SimObject, Trajectory, simulate_lift,
)
from dexdata.physics.sapien import TrajectorySimulator, rollout_lift
from dexdata.physics.tasks import count_fingers, hold_frames, lift_targets, lift_verdict
from dexdata.sim.schema import results_table

pytestmark = pytest.mark.physics
HAND = "inspire"
# hand root frame -> world: root x (thumb side) up, root y (fingers) along +x, root z (palm normal) along +y
ROOT_ROT_WORLD = np.stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], axis=1)
GRASP_AXIS_ROOT_M = np.array([0.0, 0.105, 0.042])  # cylinder axis point in the root frame at the key pose
CYLINDER_RADIUS_M, CYLINDER_HEIGHT_M = 0.022, 0.10
LIFT_M = 0.45


def cylinder(x_m: float = 0.0, y_m: float = 0.0, radius_m: float = CYLINDER_RADIUS_M,
             height_m: float = CYLINDER_HEIGHT_M, name: str = "cylinder") -> SimObject:
    """A standing cylinder resting on the table, its centre at (x, y, height / 2)."""
    mesh = trimesh.creation.cylinder(radius=radius_m, height=height_m, sections=24)
    return SimObject.from_pos_quat([mesh.vertices], [x_m, y_m, height_m / 2], [1.0, 0.0, 0.0, 0.0], name)


def root_values(pos_world_m) -> np.ndarray:
    pos = torch.as_tensor(np.asarray(pos_world_m, np.float64))[None]
    return floating_root_values(pos, torch.as_tensor(ROOT_ROT_WORLD)[None])[0].numpy()


@dataclasses.dataclass(frozen=True)
class Hand:
    model_dir: Path
    open_q: np.ndarray
    closed_q: np.ndarray


def scripted_lift(hand: Hand, obj: SimObject, standoff_m: float = 0.0, axis_root_m=GRASP_AXIS_ROOT_M,
                  close: bool = True, open_at_lift_frame: int | None = None) -> Trajectory:
    """The 64-frame approach / close / lift trajectory (module docstring). ``standoff_m`` moves the
    key pose away from the object along the palm normal; ``open_at_lift_frame`` opens the hand
    from that lift frame on."""
    palm_normal_world = ROOT_ROT_WORLD[:, 2]
    key_pos = obj.pose_world[:3, 3] - ROOT_ROT_WORLD @ np.asarray(axis_root_m) - standoff_m * palm_normal_world
    closed = hand.closed_q if close else hand.open_q
    frames = []
    for i in range(16):
        frames.append(np.concatenate([root_values(key_pos - (1 - i / 15) * 0.05 * palm_normal_world), hand.open_q]))
    for i in range(16):
        frames.append(np.concatenate([root_values(key_pos), hand.open_q + (i + 1) / 16 * (closed - hand.open_q)]))
    key_frame = len(frames) - 1
    for i in range(32):
        q = hand.open_q if open_at_lift_frame is not None and i >= open_at_lift_frame else closed
        frames.append(np.concatenate([root_values(key_pos + [0.0, 0.0, (i + 1) / 32 * LIFT_M]), q]))
    return Trajectory(np.asarray(frames, np.float32), key_frame)


@pytest.fixture(scope="module")
def hand(hand_assets) -> Hand:
    from dexdata.hands.folders import load_model_dir
    from dexdata.hands.kinematics import HandKinematics

    model_dir = hand_assets(HAND) / "model"
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    lo, hi = (t.numpy() for t in kin.joint_limits())
    direction = closing_direction(kin).numpy()
    open_q = np.clip(np.zeros(kin.num_actuated), lo, hi)
    closed_q = np.where(direction < 0, lo, np.where(direction > 0, hi, open_q))
    return Hand(model_dir, open_q, closed_q)


@pytest.fixture(scope="module")
def simulator(hand) -> TrajectorySimulator:
    return TrajectorySimulator(hand.model_dir)


@pytest.fixture(scope="module")
def full_simulator(hand) -> TrajectorySimulator:
    """Every rollout runs to its last frame (no early stop of a decided lift)."""
    return TrajectorySimulator(hand.model_dir, RolloutParams(stop_when_decided=False))


def _fields(result) -> dict:
    out = dataclasses.asdict(result)
    out.pop("wall_seconds")
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}


# -- physics ------------------------------------------------------------------------------------
def test_scripted_lift_succeeds(simulator, hand):
    obj = cylinder()
    r = rollout_lift(simulator, scripted_lift(hand, obj), obj)
    assert r.success and r.failure_reason == "ok", r
    assert LIFT_M - 0.03 < r.lift_height_m < LIFT_M + 0.01
    assert r.num_contact_fingers >= 2 and len(r.contact_fingers) == r.num_contact_fingers
    assert set(r.contact_fingers) <= set(simulator.finger_links)
    assert simulator.spec.palm_link not in r.contact_fingers
    assert r.final_object_pos_world_m[2] > CYLINDER_HEIGHT_M / 2 + 0.35
    assert abs(np.linalg.norm(r.final_object_quat_wxyz) - 1.0) < 1e-5 and r.final_object_quat_wxyz[0] >= 0
    assert r.start_penetration_m < 1e-3 and r.detail == ""
    frames = 64 + hold_frames(LiftParams(), 25.0)
    assert r.sim_seconds == pytest.approx(frames * 4 * 0.01)
    assert r.num_frames == 64 and r.key_frame == 31 and 0.0 <= r.key_frame_object_shift_m < 0.04
    assert 0 < r.wall_seconds < 10
    by_finger = rollout_lift(simulator, scripted_lift(hand, obj), obj, LiftParams(count_fingers_by="chain"))
    assert by_finger.success and 2 <= by_finger.num_contact_fingers <= r.num_contact_fingers
    assert set(by_finger.contact_fingers) <= set(simulator.spec.fingertips)


def test_fingers_are_the_palm_to_fingertip_chains(simulator):
    from dexdata.hands.derived import finger_links

    assert simulator.finger_links == set(finger_links(simulator.model, simulator.spec))
    assert simulator.spec.palm_link not in simulator.finger_links
    assert simulator.finger_of["right_hand_index_proximal"] == "right_hand_index_tip"


def test_hand_opening_during_the_lift_drops(simulator, hand):
    obj = cylinder()
    r = rollout_lift(simulator, scripted_lift(hand, obj, open_at_lift_frame=16), obj)
    assert not r.success and r.failure_reason == "dropped", r
    assert r.touched_fingers and r.lift_height_m < 0.1
    # decided once the hand has risen out of reach of the fallen cylinder: the rest is not run
    assert r.detail.startswith("frame ") and "decided" in r.detail and r.sim_seconds < 0.8 * 77 * 4 * 0.01


# -- early stop of a decided lift ---------------------------------------------------------------
EARLY_STOP_CASES = {
    "success": dict(),
    "opened at lift frame 0": dict(open_at_lift_frame=0),
    "opened at lift frame 8": dict(open_at_lift_frame=8),
    "opened at lift frame 16": dict(open_at_lift_frame=16),
    "open hand away": dict(standoff_m=0.12, close=False),
}


@pytest.mark.parametrize("case", list(EARLY_STOP_CASES))
def test_early_stop_gives_the_full_rollouts_label(simulator, full_simulator, hand, case):
    obj = cylinder()
    traj = scripted_lift(hand, obj, **EARLY_STOP_CASES[case])
    early, full = rollout_lift(simulator, traj, obj), rollout_lift(full_simulator, traj, obj)
    assert full.sim_seconds == pytest.approx(77 * 4 * 0.01) and "decided" not in full.detail
    assert (early.success, early.failure_reason) == (full.success, full.failure_reason)
    # what the verdict reads: no touch after the stop, none in the final step, lifted too little
    assert early.touched_fingers == full.touched_fingers and early.contact_links == full.contact_links
    assert early.start_penetration_m == full.start_penetration_m
    assert early.key_frame_object_shift_m == full.key_frame_object_shift_m
    if case == "success":
        assert early.success and _fields(early) == _fields(full)  # never decided early: the same rollout
        return
    assert early.failure_reason == ("never_touched" if case == "open hand away" else "dropped")
    assert early.contact_links == [] and early.lift_height_m < 0.35 and full.lift_height_m < 0.35
    assert early.sim_seconds < full.sim_seconds and "decided: the object cannot rise 0.35 m" in early.detail
    assert early.max_object_speed_m_s <= full.max_object_speed_m_s + 1e-12
    # the detail names the last frame run
    assert early.detail.split(":")[0] == f"frame {round(early.sim_seconds / 0.04) - 1}"


def test_early_stop_needs_the_hand_out_of_reach(simulator, hand):
    """The hand that let go stays above the cylinder's top only from the late lift on: no stop
    while the hand's bound (root height minus hand_reach_m minus the margin) is below it."""
    obj = cylinder()
    traj = scripted_lift(hand, obj, open_at_lift_frame=0)
    r = rollout_lift(simulator, traj, obj)
    stop = int(r.detail.split(":")[0].split()[1])
    root_z = traj.frames[:, 2].astype(np.float64)
    later = root_z[stop + 1:].min()
    assert later - simulator.hand_reach_m - 0.02 > CYLINDER_HEIGHT_M  # above the top when it stopped ...
    assert root_z[31] - simulator.hand_reach_m < CYLINDER_HEIGHT_M  # ... not at the key frame
    assert 0.15 < simulator.hand_reach_m < 0.25  # the Inspire hand is about 0.2 m long


def test_hand_reach_bounds_every_configuration(hand):
    """hand_reach_m is at least the distance of every collision-shape point from the root link
    origin, in random joint configurations within the limits (real SAPIEN poses)."""
    import sapien

    sim = TrajectorySimulator(hand.model_dir)
    lo, hi = np.asarray(sim.robot.get_qlimits(), np.float64).T
    lo[:6], hi[:6] = -1.0, 1.0  # the floating root: any pose
    rng = np.random.default_rng(0)
    farthest = 0.0
    for _ in range(30):
        sim.robot.set_qpos(rng.uniform(lo, hi).astype(np.float32))
        root = sim._root_link.entity_pose
        for link in sim.links:
            for shape in link.collision_shapes:
                assert isinstance(shape, sapien.physx.PhysxCollisionShapeConvexMesh)  # the Inspire hand's
                m = (link.entity_pose * shape.local_pose).to_transformation_matrix()
                pts = (np.asarray(shape.get_vertices(), np.float64) * shape.get_scale()) @ m[:3, :3].T + m[:3, 3]
                farthest = max(farthest, float(np.linalg.norm(pts - root.p, axis=1).max()))
    assert farthest <= sim.hand_reach_m
    assert farthest > 0.7 * sim.hand_reach_m  # and not loose by much


def test_open_hand_away_from_the_object_never_touches(simulator, hand):
    obj = cylinder()
    r = rollout_lift(simulator, scripted_lift(hand, obj, standoff_m=0.12, close=False), obj)
    assert not r.success and r.failure_reason == "never_touched", r
    assert r.touched_fingers == [] and r.contact_fingers == [] and abs(r.lift_height_m) < 1e-3


def test_hand_inside_the_object_is_penetration_at_start(simulator, hand):
    obj = cylinder()
    traj = scripted_lift(hand, obj, axis_root_m=[0.0, 0.105, 0.0])  # palm through the cylinder axis
    r = rollout_lift(simulator, Trajectory(traj.frames[16:], 15), obj)  # start at the key pose
    assert not r.success and r.failure_reason == "penetration_at_start", r
    assert r.start_penetration_m > RolloutParams().start_penetration_tol_m
    assert simulator.spec.palm_link in r.detail
    assert r.sim_seconds == pytest.approx(0.01)  # stopped after the first step


def test_object_speed_limit_labels_unstable(hand):
    obj = cylinder()
    sim = TrajectorySimulator(hand.model_dir, RolloutParams(max_object_speed_m_s=0.1))
    r = rollout_lift(sim, scripted_lift(hand, obj), obj)  # lifting moves the object at ~0.35 m/s
    assert not r.success and r.failure_reason == "unstable"
    assert "object speed" in r.detail and r.sim_seconds < 3.0


def test_rollouts_are_deterministic_and_independent_of_history(simulator, hand):
    obj = cylinder()
    lift = scripted_lift(hand, obj)
    drop = scripted_lift(hand, obj, open_at_lift_frame=8)  # stops early once decided
    fresh = rollout_lift(TrajectorySimulator(hand.model_dir), lift, obj)
    fresh_drop = rollout_lift(TrajectorySimulator(hand.model_dir), drop, obj)
    other = cylinder(radius_m=0.02, height_m=0.09, name="other")
    first_drop = rollout_lift(simulator, drop, obj)  # same object, dropped
    again = rollout_lift(simulator, lift, obj)
    rollout_lift(simulator, scripted_lift(hand, other), other)
    after_other = rollout_lift(simulator, lift, obj)
    assert _fields(fresh) == _fields(again) == _fields(after_other)
    assert _fields(fresh_drop) == _fields(first_drop) == _fields(rollout_lift(simulator, drop, obj))
    assert "decided" in fresh_drop.detail


def test_parsed_hand_is_reused_and_reread_when_its_files_change(hand, tmp_path):
    """The hand's URDF is parsed once per file version: a simulator built from the cached
    articulation builder rolls out exactly as one that parsed the file itself."""
    import os
    import shutil

    from dexdata.physics.cache import file_key
    from dexdata.physics.sapien import scene

    def builders_of(urdf):
        key = file_key(urdf)
        return [b for k, b in scene._builders.items() if k[0] == key]

    obj = cylinder()
    lift = scripted_lift(hand, obj)
    cached = rollout_lift(TrajectorySimulator(hand.model_dir), lift, obj)
    builder = builders_of(hand.model_dir / "sim_floating.urdf")
    TrajectorySimulator(hand.model_dir)
    assert len(builder) == 1 and builders_of(hand.model_dir / "sim_floating.urdf") == builder  # reused
    model = tmp_path / "model"
    shutil.copytree(hand.model_dir, model)  # meshes are referenced by absolute path
    urdf = model / "sim_floating.urdf"
    parsed = rollout_lift(TrajectorySimulator(model), lift, obj)  # another file: parsed anew
    first = builders_of(urdf)
    assert len(first) == 1 and first[0] is not builder[0]
    st = urdf.stat()
    os.utime(urdf, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # a new version of the file
    reparsed = rollout_lift(TrajectorySimulator(model), lift, obj)
    assert len(builders_of(urdf)) == 1 and builders_of(urdf)[0] is not first[0]
    assert _fields(cached) == _fields(parsed) == _fields(reparsed)


def test_rollout_is_reproducible_in_a_new_process(simulator, hand, tmp_path):
    import json
    import subprocess
    import sys

    obj = cylinder()
    lift = scripted_lift(hand, obj)
    np.save(tmp_path / "frames.npy", lift.frames)
    np.save(tmp_path / "part.npy", obj.parts_obj_m[0])
    np.save(tmp_path / "pose.npy", obj.pose_world)
    script = (
        "import json, sys, numpy as np\n"
        "from dexdata.physics import SimObject, Trajectory\n"
        "from dexdata.physics.sapien import TrajectorySimulator, rollout_lift\n"
        "d = sys.argv[1]\n"
        "obj = SimObject((np.load(d + '/part.npy'),), np.load(d + '/pose.npy'), 'cylinder')\n"
        "r = rollout_lift(TrajectorySimulator(sys.argv[2]), Trajectory(np.load(d + '/frames.npy'), 31), obj)\n"
        "print(json.dumps([r.failure_reason, r.final_object_pos_world_m.tolist(), r.lift_height_m]))\n"
    )
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(hand.model_dir)], capture_output=True,
                         text=True, check=True, timeout=120)
    here = rollout_lift(simulator, lift, obj)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [here.failure_reason,
                                                               here.final_object_pos_world_m.tolist(),
                                                               here.lift_height_m]


def test_simulate_lift_batch_and_table(hand, backend):
    obj = cylinder()
    away = scripted_lift(hand, obj, standoff_m=0.12, close=False)
    trajectories = [scripted_lift(hand, obj), {"frames": away.frames, "key_frame": away.key_frame}]
    results = simulate_lift(hand.model_dir, trajectories, obj, backend=backend)
    assert [r.failure_reason for r in results] == ["ok", "never_touched"]
    table = results_table(results)
    assert table.num_rows == 2
    assert table.schema.field("final_object_pos_world_m").type == pa.list_(pa.float64(), 3)
    assert table.schema.field("final_object_quat_wxyz").type == pa.list_(pa.float64(), 4)
    assert table.schema.field("contact_fingers").type == pa.list_(pa.string())
    assert table.schema.field("num_contact_fingers").type == pa.int32()
    rows = table.to_pylist()
    assert rows[0]["success"] and not rows[1]["success"] and rows[1]["trajectory_index"] == 1
    assert rows[0]["lift_height_m"] == pytest.approx(results[0].lift_height_m)
    assert rows[0]["contact_fingers"] == results[0].contact_fingers
    assert all(r["failure_reason"] in FAILURE_REASONS for r in rows)
    assert all(f.metadata[b"unit"] == b"m" for f in table.schema if f.name.endswith("_m"))


def test_asset_object_at_its_stable_pose_rests_untouched(simulator, hand, object_assets):
    import pyarrow.parquet as pq

    work = object_assets()
    objects = pq.read_table(work / "assets" / "objects.parquet").to_pylist()
    row = next(o for o in objects if o["object_id"].startswith("t-cylinder") and o["scale_m"] == 0.08)
    pose = next(p for p in pq.read_table(work / "assets" / "stable_poses.parquet").to_pylist()
                if p["object_id"] == row["object_id"] and p["scale_m"] == 0.08 and p["stable"])
    obj = SimObject.from_coacd_dir(work / row["coacd_dir"], 0.08, pose["pos_table_m"], pose["quat_wxyz_table"])
    traj = scripted_lift(hand, cylinder(), standoff_m=0.30, close=False)  # 30 cm off the 8 cm object
    r = rollout_lift(simulator, traj, obj)
    assert r.failure_reason == "never_touched"
    assert np.abs(r.final_object_pos_world_m - np.asarray(pose["pos_table_m"])).max() < 2e-3


# -- bad input ----------------------------------------------------------------------------------
def test_bad_inputs_name_the_problem(simulator, hand, tmp_path):
    obj = cylinder()
    good = scripted_lift(hand, obj)
    nan = good.frames.copy()
    nan[5, 8] = np.nan
    with pytest.raises(ValueError, match=r"trajectory 1: 1 non-finite values in frames \(first at frame 5, column 8\)"):
        simulate_lift(hand.model_dir, [good, Trajectory(nan, 31)], obj)
    with pytest.raises(ValueError, match=r"13 columns, expected 6 \+ 6 = 12"):
        rollout_lift(simulator, Trajectory(np.zeros((4, 13), np.float32), 0), obj)
    with pytest.raises(ValueError, match="2-D"):
        rollout_lift(simulator, Trajectory(np.zeros(12, np.float32), 0), obj)
    with pytest.raises(ValueError, match="key_frame 64 is outside the 64 frames"):
        rollout_lift(simulator, Trajectory(good.frames, 64), obj)
    with pytest.raises(ValueError, match="2 trajectories but 3 objects"):
        simulate_lift(hand.model_dir, [good, good], [obj, obj, obj])
    with pytest.raises(ValueError, match=r"object 'flat': part 0 has shape \(3, 3\)"):
        rollout_lift(simulator, good, SimObject((np.zeros((3, 3)),), np.eye(4), "flat"))
    with pytest.raises(ValueError, match="not a proper rotation"):
        rollout_lift(simulator, good, SimObject(obj.parts_obj_m, np.diag([1.0, 1.0, -1.0, 1.0]), "mirror"))
    with pytest.raises(TypeError, match="'frames' and 'key_frame'"):
        rollout_lift(simulator, {"frames": good.frames}, obj)
    with pytest.raises(FileNotFoundError, match=r"sim_floating\.urdf: the floating hand's simulation URDF is missing"):
        TrajectorySimulator(tmp_path)
    with pytest.raises(FileNotFoundError, match="no part_"):
        SimObject.from_coacd_dir(tmp_path, 0.1, [0, 0, 0], [1, 0, 0, 0])
    with pytest.raises(ValueError, match="whole number of physics steps"):
        TrajectorySimulator(hand.model_dir, RolloutParams(control_hz=30.0))
    with pytest.raises(ValueError, match="count_fingers_by"):
        LiftParams(count_fingers_by="finger")


# -- task logic (no physics) --------------------------------------------------------------------
FINGER_OF = {"index_1": "index_tip", "index_2": "index_tip", "thumb_1": "thumb_tip"}


def _obs(lift_m: float = 0.42, final=("index_1", "thumb_1"), touched=("index_1", "thumb_1"),
         **kw) -> RolloutObservation:
    """A synthetic observation: the object lifted ``lift_m``, these links touching it."""
    base = dict(
        start_com_world_m=np.array([0.0, 0.0, 0.05]), final_com_world_m=np.array([0.0, 0.0, 0.05 + lift_m]),
        final_object_pos_world_m=np.zeros(3), final_object_quat_wxyz=np.array([1.0, 0, 0, 0]),
        key_frame_com_world_m=None, start_penetration_m=0.0, start_penetrating_links=[],
        touched_links=sorted(touched), final_contact_links=sorted(final), max_object_speed_m_s=0.3, unstable=None,
        frames_run=77, steps_run=308, sim_seconds=3.08, wall_seconds=0.1,
    )
    return RolloutObservation(**{**base, **kw})


def test_lift_verdict_rules():
    p = LiftParams()
    assert lift_verdict(_obs(), p, FINGER_OF) == (True, "ok")
    assert lift_verdict(_obs(lift_m=0.3501), p, FINGER_OF) == (True, "ok")  # >= lift_height_m - lift_tolerance_m
    assert lift_verdict(_obs(lift_m=0.3499), p, FINGER_OF) == (False, "dropped")
    assert lift_verdict(_obs(final=("index_1",)), p, FINGER_OF) == (False, "few_fingers")
    assert lift_verdict(_obs(final=("index_1", "palm")), p, FINGER_OF) == (False, "few_fingers")
    assert lift_verdict(_obs(touched=("palm",), final=("palm",)), p, FINGER_OF) == (False, "never_touched")
    assert lift_verdict(_obs(unstable="frame 3: non-finite"), p, FINGER_OF) == (False, "unstable")
    assert lift_verdict(_obs(start_penetrating_links=["palm"]), p, FINGER_OF) == (False, "penetration_at_start")
    two_links_one_finger = _obs(final=("index_1", "index_2"))
    assert lift_verdict(two_links_one_finger, p, FINGER_OF) == (True, "ok")
    assert lift_verdict(two_links_one_finger, LiftParams(count_fingers_by="chain"), FINGER_OF) == (False, "few_fingers")
    assert count_fingers(["index_2", "index_1", "palm", "thumb_1"], FINGER_OF, "chain") == ["index_tip", "thumb_tip"]
    assert count_fingers(["index_2", "index_1", "palm"], FINGER_OF, "link") == ["index_1", "index_2"]


def test_lift_targets_hold_the_last_frame():
    frames = np.arange(3 * 8, dtype=np.float64).reshape(3, 8)
    assert hold_frames(LiftParams(), 25.0) == 13  # 0.5 s at 25 Hz, rounded up
    assert hold_frames(LiftParams(hold_time_s=0.0), 25.0) == 0
    targets = lift_targets(frames, LiftParams(hold_time_s=0.2), 25.0)
    assert targets.shape == (8, 8)
    assert np.array_equal(targets[:3], frames) and np.all(targets[3:] == frames[-1])


def test_params_from_config():
    p = LiftParams.from_config({"lift_height_m": 0.3, "hold_time_s": 1.0, "unrelated": 1})
    assert (p.lift_height_m, p.hold_time_s, p.lift_tolerance_m) == (0.3, 1.0, 0.05)
    r = RolloutParams.from_config({"friction": 0.5, "root_stiffness_n_per_m": 2e4})
    assert (r.friction, r.root_stiffness_n_per_m, r.object_mass_kg) == (0.5, 2e4, 0.1)
