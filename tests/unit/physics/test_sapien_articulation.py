"""The articulation task on the SAPIEN backend (:mod:`dexdata.physics.sapien.rollout`): real SAPIEN physics,
the Inspire hand, procedural articulated objects (:mod:`dexdata.objects.articulated`).

Scripted openings (how they were found). Every object stands on the table at the world origin,
turned +90 deg about z (its front, object +x, faces world +y), so that no hand orientation below
has its palm normal along world +-x, the gimbal lock of the root's intrinsic x-y-z angles. A grip
is the hand root's orientation in the object frame and the handle point (``handle_pos_obj_m``) in
the root frame at the key pose; the root frame has x on the thumb side, y along the fingers and z
the palm normal. The trajectory: 10 frames approaching the key pose (from 3 cm away), 12 frames
closing the fingers (index to pinky MCP to ``HOOK_RAD``, the thumb open), then 30 frames moving
the key pose as if it were fixed to the moving link while the joint opens by ``amount``
(translation along the drawer axis; rotation about the hinge line, the root position turned about
the line and its orientation with it, converted to angles with ``continuous_euler_xyz``), then
the 0.3 s hold.

- ``drawer`` seed 4 (bar handle 0.13 m long, 28.8 mm finger clearance, handle 0.123 m up, travel
  0.23 m): fingers pointing down, palm facing the drawer front, the bar at (-4, 130, 37.5) mm in
  the root frame, between the straight fingers and the palm; the fingers curl behind the bar and
  the hand pulls 0.15 m. Found by a grid over y in {115, 125, 135, 145} mm and z in {30, 35, 40,
  45} mm (all 16 opened, with the fingers closed to their limit), then over the closing angle:
  with -0.8 rad all 27 shifts of the grip by {-10, 0, 10} mm in x, {-5, 0, 5} mm in y and z open
  0.1555-0.1566 m with 4 finger links on the bar (-0.6 rad: 24 of 27; -0.5 rad: 3). Closing to
  the joint limit also opens, but the squeeze turns the hand's root up to 0.14 rad off its target
  (see docs/simulate.md, "Squeezing hard shifts the hand").
- ``lid_box`` seed 347 (tab 19.9 mm out, 47 mm wide, lid 12.8 mm thick): palm up, straight fingers
  pointing at the box under the tab, the tab's centre at (8, 178, 25) mm in the root frame (the
  finger tops 1 mm below the tab); the hand turns 0.7 rad about the hinge and the lid rides on the
  fingertips. Grid: x in {-3, 8, 18} mm, y in {172, 176, 180} mm, z in {24, 27} mm: every y >= 176
  mm opened ~0.68 rad with 2-3 fingertips under the tab, y = 172 mm left only the middle finger
  under it (few_fingers, used below); all 27 shifts of the chosen grip by {-5, 0, 5} mm in x and
  {-2, 0, 2} mm in y and z opened 0.67-0.69 rad.
- ``door_cabinet`` seed 17 (side hinge on the -y edge, ``opening_sign`` -1, square bar handle):
  the drawer's hook turned to a vertical bar (fingers horizontal, towards the free edge), the hand
  turning 0.75 rad about the hinge; with -0.8 rad all 27 shifts opened 0.78-0.81 rad.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import torch
from scipy.spatial.transform import Rotation

from dexdata.objects.articulated import ARTICULATED_FAMILIES, read_articulation, write_articulated
from dexdata.hands.kinematics import floating_root_values
from dexdata.motion.euler import continuous_euler_xyz, euler_xyz_matrix
from dexdata.physics import (
    ARTICULATION_FAILURE_REASONS, ArticulatedSimObject, ArticulationObservation, ArticulationParams,
    RolloutParams, SimObject, SimParams, Trajectory, floating_hand, get_backend, simulate_articulation,
)
from dexdata.physics.batch import articulation_item
from dexdata.physics.sapien import TrajectorySimulator, rollout_articulation
from dexdata.physics.tasks import articulation_targets, articulation_verdict, hold_frames, opening_of, required_opening
from dexdata.sim.schema import articulation_results_table

pytestmark = pytest.mark.physics
HAND = "inspire"
HOOK_RAD = -0.8  # index, middle, ring and pinky MCP targets of a hook (their closed limit is -1.34 rad)
YAW_RAD = np.pi / 2  # object +x -> world +y


@dataclasses.dataclass(frozen=True)
class Grip:
    """A scripted grip: object family and seed, the root orientation in the object frame (columns:
    root x, y, z), the handle point in the root frame at the key pose, the root-frame direction the
    hand approaches from, and the opening motion."""

    family: str
    seed: int
    rot_hand_obj: np.ndarray
    handle_root_m: np.ndarray
    approach_dir_root: np.ndarray
    amount: float  # joint travel of the scripted motion, in the opening direction (rad or m)
    hook: bool  # curl the four fingers to HOOK_RAD (else the hand stays open)


def _rot(x, y, z) -> np.ndarray:
    r = np.stack([x, y, z], axis=1).astype(np.float64)
    assert np.allclose(r.T @ r, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    return r


DRAWER = Grip("drawer", 4, _rot([0, 1, 0], [0, 0, -1], [-1, 0, 0]), np.array([-0.004, 0.130, 0.0375]),
              np.array([0.0, 0.0, -1.0]), 0.15, True)
LID = Grip("lid_box", 347, _rot([0, 1, 0], [-1, 0, 0], [0, 0, 1]), np.array([0.008, 0.178, 0.025]),
           np.array([0.0, -1.0, 0.0]), 0.7, False)
DOOR = Grip("door_cabinet", 17, _rot([0, 0, 1], [0, 1, 0], [-1, 0, 0]), np.array([-0.004, 0.130, 0.0375]),
            np.array([0.0, 0.0, -1.0]), 0.75, True)


@dataclasses.dataclass(frozen=True)
class Hand:
    model_dir: Path
    open_q: np.ndarray
    hook_q: np.ndarray


@pytest.fixture(scope="module")
def hand(hand_assets) -> Hand:
    from dexdata.hands.folders import load_model_dir
    from dexdata.hands.kinematics import HandKinematics

    model_dir = hand_assets(HAND) / "model"
    _, model, _ = load_model_dir(model_dir)
    kin = HandKinematics(model, dtype=torch.float64)
    assert kin.actuated_names[2:] == [f"right_hand_{f}_MCP_joint" for f in ("index", "middle", "ring", "pinky")]
    open_q = np.zeros(kin.num_actuated)
    hook_q = open_q.copy()
    hook_q[2:] = HOOK_RAD
    return Hand(model_dir, open_q, hook_q)


@pytest.fixture(scope="module")
def simulator(hand) -> TrajectorySimulator:
    return TrajectorySimulator(hand.model_dir)


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("articulated")
    out = {}
    for g in (DRAWER, LID, DOOR):
        out[g.family] = root / f"{g.family}-{g.seed}"
        write_articulated(g.family, g.seed, out[g.family])
    return out


def placed(folders, grip: Grip, **kw) -> ArticulatedSimObject:
    return ArticulatedSimObject.on_table(folders[grip.family], yaw_rad=YAW_RAD, **kw)


def joint_motion_obj(inter: dict, delta: float) -> np.ndarray:
    """(4, 4) motion of the moving link in the object frame when its joint moves by ``delta``."""
    axis, origin = np.asarray(inter["axis_obj"], np.float64), np.asarray(inter["origin_obj_m"], np.float64)
    t = np.eye(4)
    if inter["type"] == "prismatic":
        t[:3, 3] = axis * delta
    else:
        t[:3, :3] = Rotation.from_rotvec(axis * delta).as_matrix()
        t[:3, 3] = origin - t[:3, :3] @ origin
    return t


def scripted_opening(hand: Hand, obj: ArticulatedSimObject, grip: Grip, *, handle_root_m=None,
                     release: bool = False, withdraw_m: float = 0.0) -> Trajectory:
    """Approach (10 frames), close (12), move with the opening joint (30) (module docstring).
    ``release``: open the fingers again (6 frames) before the motion; ``withdraw_m``: after the
    motion, slide the hand back along its approach direction (8 frames)."""
    inter = read_articulation(obj.folder)["interactable"]
    handle_root = np.asarray(grip.handle_root_m if handle_root_m is None else handle_root_m, np.float64)
    key = np.eye(4)  # root frame -> object frame at the key pose
    key[:3, :3] = grip.rot_hand_obj
    key[:3, 3] = np.asarray(inter["handle_pos_obj_m"]) - grip.rot_hand_obj @ handle_root
    shift = lambda d: np.vstack([np.hstack([np.eye(3), (grip.rot_hand_obj @ grip.approach_dir_root * d)[:, None]]),
                                 [0, 0, 0, 1]])
    grip_q = hand.hook_q if grip.hook else hand.open_q
    poses, qs = [], []
    for i in range(10):
        poses.append(shift((1 - i / 9) * 0.03) @ key)
        qs.append(hand.open_q)
    for i in range(12):
        poses.append(key)
        qs.append(hand.open_q + (i + 1) / 12 * (grip_q - hand.open_q))
    key_frame = len(poses) - 1
    if release:
        for i in range(6):
            poses.append(key)
            qs.append(grip_q + (i + 1) / 6 * (hand.open_q - grip_q))
        grip_q = hand.open_q
    for i in range(30):
        poses.append(joint_motion_obj(inter, inter["opening_sign"] * grip.amount * (i + 1) / 30) @ key)
        qs.append(grip_q)
    if withdraw_m:
        last = poses[-1]
        for i in range(8):
            back = np.eye(4)
            back[:3, 3] = grip.approach_dir_root * withdraw_m * (i + 1) / 8  # root frame
            poses.append(last @ back)
            qs.append(grip_q)
    world = np.asarray(obj.pose_world) @ np.asarray(poses)
    angles = continuous_euler_xyz(world[:, :3, :3])
    assert np.abs(np.diff(angles, axis=0)).max() < 0.1  # continuous: no wrap or flip
    assert np.abs(euler_xyz_matrix(angles) - world[:, :3, :3]).max() < 1e-4
    frames = np.concatenate([world[:, :3, 3], angles, np.asarray(qs)], axis=1)
    return Trajectory(frames.astype(np.float32), key_frame)


def far_away(hand: Hand, frames: int = 10) -> Trajectory:
    """The open hand 0.6 m from the object, still."""
    root = floating_root_values(torch.tensor([[0.6, 0.6, 0.3]], dtype=torch.float64),
                                torch.eye(3, dtype=torch.float64)[None])[0].numpy()
    return Trajectory(np.tile(np.concatenate([root, hand.open_q]), (frames, 1)).astype(np.float32), 0)


def _fields(result) -> dict:
    out = dataclasses.asdict(result)
    out.pop("wall_seconds")
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}


# -- loading ------------------------------------------------------------------------------------
@pytest.mark.parametrize("family", ARTICULATED_FAMILIES)
def test_generated_objects_load_closed_with_the_hand(simulator, hand, tmp_path, family):
    p = ArticulationParams()
    for seed in (0, 1):
        folder = tmp_path / f"{family}-{seed}"
        meta = write_articulated(family, seed, folder)
        inter = meta["interactable"]
        obj = ArticulatedSimObject.on_table(folder, x_m=0.05, y_m=-0.02, yaw_rad=0.3)
        targets = articulation_targets(far_away(hand).frames, p, 25.0)
        obs = simulator.run(targets, obj)  # the core dispatches on the object's type
        assert isinstance(obs, ArticulationObservation)
        assert (obs.moving_link, obs.joint_name, obs.joint_type) == (inter["link"], inter["joint"], inter["type"])
        assert obs.start_joint_value == inter["closed"]  # set exactly (float32 0.0)
        assert len(obs.joint_values) == len(targets) + 1 and obs.frames_run == len(targets)
        assert np.abs(obs.joint_values - inter["closed"]).max() < 1e-3, (family, seed, obs.joint_values)
        assert obs.unstable is None and obs.start_penetrating_links == [] and obs.start_penetration_m == 0.0
        assert obs.touched_links == obs.touched_other_links == []
        assert obs.max_link_speed_m_s < 0.05
        assert articulation_verdict(obs, p, simulator.finger_of) == (False, "never_touched")
        # the moving link's entity is in the scene, named after the object's link
        names = {link.entity.name for link in simulator.art_links}
        assert f"dexdata_object/{inter['link']}" in names and len(names) == len(meta["links"])
        partly = ArticulatedSimObject.on_table(folder, joint_value=inter["open_target"])
        obs = simulator.run_articulated(articulation_targets(far_away(hand, 1).frames, p, 25.0), partly)
        assert obs.start_joint_value == pytest.approx(inter["open_target"], abs=1e-6)


# -- scripted openings ----------------------------------------------------------------------------
def test_scripted_drawer_pull_opens(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    r = rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj)
    assert r.success and r.failure_reason == "ok", r
    assert (r.joint_type, r.joint_unit, r.moving_link, r.object_name) == ("prismatic", "m", "drawer", "drawer-4")
    assert r.required_opening == pytest.approx(0.1)  # min(open_m, open_target - closed) = min(0.1, 0.1)
    assert 0.14 < r.opening < 0.17 and r.opening_max >= r.opening - 1e-9
    assert r.opening == pytest.approx(r.final_joint_value - r.start_joint_value) and r.start_joint_value == 0.0
    assert 0.0 <= r.key_frame_opening < 0.02  # the hook itself barely moves the drawer
    assert r.num_contact_fingers >= 2 and set(r.contact_fingers) <= simulator.finger_links
    assert simulator.spec.palm_link not in r.contact_fingers
    assert set(r.touched_fingers) >= set(r.contact_fingers) and r.touched_other_links == []
    assert r.start_penetration_m < 1e-3 and r.detail == "" and r.max_link_speed_m_s < 1.0
    frames = 52 + hold_frames(ArticulationParams(), 25.0)
    assert hold_frames(ArticulationParams(), 25.0) == 8  # ceil(0.3 s * 25 Hz)
    assert r.num_frames == 52 and r.key_frame == 21 and len(r.joint_values) == frames + 1
    assert r.sim_seconds == pytest.approx(frames * 4 * 0.01)
    by_finger = rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj,
                                     ArticulationParams(count_fingers_by="chain"))
    assert by_finger.success and set(by_finger.contact_fingers) <= set(simulator.spec.fingertips)
    strict = rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj, ArticulationParams(open_m=0.2))
    assert strict.required_opening == pytest.approx(0.1)  # capped by the object's target
    assert rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj,
                                ArticulationParams(open_m=0.05)).required_opening == pytest.approx(0.05)


def test_scripted_lid_lift_opens(simulator, hand, folders):
    obj = placed(folders, LID)
    traj = scripted_opening(hand, obj, LID)
    r = rollout_articulation(simulator, traj, obj)
    assert r.success and r.failure_reason == "ok", r
    assert (r.joint_type, r.joint_unit, r.moving_link) == ("revolute", "rad", "lid")
    assert r.required_opening == pytest.approx(0.5)
    assert 0.6 < r.opening < 0.75  # the hand turned 0.7 rad
    assert r.num_contact_fingers >= 2 and r.touched_other_links == []
    # the root angles turn smoothly about the hinge (world +x after the +90 deg yaw)
    angles = traj.frames[:, 3:6].astype(np.float64)
    assert np.abs(angles[-1] - angles[0]).max() == pytest.approx(0.7, abs=1e-3)


def test_scripted_door_swing_opens_with_negative_sign(simulator, hand, folders):
    obj = placed(folders, DOOR)
    r = rollout_articulation(simulator, scripted_opening(hand, obj, DOOR), obj)
    assert r.success and r.failure_reason == "ok", r
    assert read_articulation(folders["door_cabinet"])["interactable"]["opening_sign"] == -1
    assert r.final_joint_value < -0.7 and 0.7 < r.opening < 0.9  # opening is signed along the opening direction
    assert r.num_contact_fingers >= 2


def test_fingers_opened_before_the_pull_is_not_opened(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    r = rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER, release=True), obj)
    assert not r.success and r.failure_reason == "not_opened", r
    assert r.touched_fingers and abs(r.opening) < 0.005 and r.contact_fingers == []


def test_open_hand_pull_never_touches_the_drawer(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    open_grip = dataclasses.replace(DRAWER, hook=False)  # the bar stays between the straight fingers and the palm
    r = rollout_articulation(simulator, scripted_opening(hand, obj, open_grip), obj)
    assert not r.success and r.failure_reason == "never_touched", r
    assert r.touched_fingers == [] and abs(r.opening) < 1e-4


def test_lid_dropped_after_lifting_is_not_opened(simulator, hand, folders):
    obj = placed(folders, LID)
    r = rollout_articulation(simulator, scripted_opening(hand, obj, LID, withdraw_m=0.05), obj)
    assert not r.success and r.failure_reason == "not_opened", r
    assert r.opening_max > 0.6 and r.opening < 0.05  # judged at the end of the hold, not at the best frame


def test_one_fingertip_under_the_lid_is_few_fingers(simulator, hand, folders):
    obj = placed(folders, LID)
    traj = scripted_opening(hand, obj, LID, handle_root_m=[0.008, 0.172, 0.025])  # only the middle finger reaches
    r = rollout_articulation(simulator, traj, obj)
    assert not r.success and r.failure_reason == "few_fingers", r
    assert r.opening > 0.6 and r.contact_links == ["right_hand_middle_middle"]


def test_hand_inside_the_object_is_penetration_at_start(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    traj = scripted_opening(hand, obj, DRAWER, handle_root_m=[-0.004, 0.06, 0.0])  # the bar through the palm
    r = rollout_articulation(simulator, Trajectory(traj.frames[9:], 12), obj)  # start at the key pose
    assert not r.success and r.failure_reason == "penetration_at_start", r
    assert r.start_penetration_m > RolloutParams().start_penetration_tol_m
    assert simulator.spec.palm_link in r.detail and r.sim_seconds == pytest.approx(0.01)
    assert len(r.joint_values) == 1 and np.isnan(r.key_frame_opening)


def test_link_speed_limit_labels_unstable(hand, folders):
    obj = placed(folders, DRAWER)
    sim = TrajectorySimulator(hand.model_dir, RolloutParams(max_object_speed_m_s=0.05))
    r = rollout_articulation(sim, scripted_opening(hand, obj, DRAWER), obj)  # the pull moves it at ~0.13 m/s
    assert not r.success and r.failure_reason == "unstable"
    assert "object link 'drawer' speed" in r.detail and r.sim_seconds < 1.5


# -- determinism and batch ------------------------------------------------------------------------
def test_rollouts_are_deterministic_and_independent_of_history(simulator, hand, folders):
    drawer, lid = placed(folders, DRAWER), placed(folders, LID)
    pull, lift = scripted_opening(hand, drawer, DRAWER), scripted_opening(hand, lid, LID)
    fresh = rollout_articulation(TrajectorySimulator(hand.model_dir), pull, drawer)
    first = rollout_articulation(simulator, pull, drawer)
    rollout_articulation(simulator, lift, lid)
    rollout_articulation(simulator, scripted_opening(hand, drawer, DRAWER, release=True), drawer)
    again = rollout_articulation(simulator, pull, drawer)
    assert _fields(fresh) == _fields(first) == _fields(again)
    assert _fields(rollout_articulation(simulator, lift, lid)) == _fields(rollout_articulation(simulator, lift, lid))


def test_object_urdf_parsed_once_rolls_out_as_a_fresh_parse(simulator, hand, folders, tmp_path):
    """An articulated object's URDF is parsed once per file version (its articulation builder is
    reused for every rollout's scene): a copy of the folder, parsed anew, gives the same rollout."""
    from dexdata.physics.cache import file_key
    from dexdata.physics.sapien import scene

    drawer = placed(folders, DRAWER)
    pull = scripted_opening(hand, drawer, DRAWER)
    cached = rollout_articulation(simulator, pull, drawer)
    copy = tmp_path / "drawer-copy"
    shutil.copytree(folders["drawer"], copy)
    moved = ArticulatedSimObject(copy, drawer.pose_world, name=drawer.label)
    parsed = rollout_articulation(simulator, pull, moved)
    key = file_key(copy / "mobility.urdf")
    assert sum(k[0] == key for k in scene._builders) == 1  # parsed on first use, then cached
    assert _fields(parsed) == _fields(cached) == _fields(rollout_articulation(simulator, pull, moved))


def test_simulate_articulation_batch_and_table(hand, folders, backend, skip_unbuilt):
    skip_unbuilt(backend, "articulation_rollouts")
    drawer, lid = placed(folders, DRAWER), placed(folders, LID)
    release = scripted_opening(hand, drawer, DRAWER, release=True)
    # the lid with a 2 mm withdraw: fingertips settled on it in every engine (test_mujoco_articulation.py says why)
    trajectories = [scripted_opening(hand, drawer, DRAWER), {"frames": release.frames, "key_frame": release.key_frame},
                    scripted_opening(hand, lid, LID, withdraw_m=0.002)]
    results = simulate_articulation(hand.model_dir, trajectories, [drawer, drawer, lid], backend=backend)
    assert [r.failure_reason for r in results] == ["ok", "not_opened", "ok"]
    table = articulation_results_table(results)
    assert table.num_rows == 3 and table.schema.metadata[b"dexdata.schema"] == b"articulation_results"
    assert table.schema.field("contact_fingers").type == pa.list_(pa.string())
    assert table.schema.field("joint_values").type == pa.list_(pa.float64())
    assert table.schema.field("num_contact_fingers").type == pa.int32()
    assert table.schema.field("opening").metadata[b"unit"] == b"rad or m (joint_unit)"
    assert all(f.metadata[b"unit"] == b"m" for f in table.schema if f.name.endswith("_m"))
    rows = table.to_pylist()
    assert [r["trajectory_index"] for r in rows] == [0, 1, 2]
    assert [r["joint_unit"] for r in rows] == ["m", "m", "rad"]
    assert rows[0]["success"] and not rows[1]["success"]
    assert rows[2]["opening"] == pytest.approx(results[2].opening)
    assert rows[0]["contact_fingers"] == results[0].contact_fingers
    assert rows[0]["joint_values"] == results[0].joint_values.tolist()
    assert all(r["failure_reason"] in ARTICULATION_FAILURE_REASONS for r in rows)
    shared = simulate_articulation(hand.model_dir, [trajectories[0]], drawer, backend=backend)  # one object for all
    assert _fields(shared[0]) == _fields(results[0])


def test_articulation_rollouts_keep_order_and_a_batch_of_one_is_the_same_rollout(hand, folders, backend, skip_unbuilt):
    skip_unbuilt(backend, "articulation_rollouts")
    drawer, lid = placed(folders, DRAWER), placed(folders, LID)
    trajs = [scripted_opening(hand, lid, LID), scripted_opening(hand, drawer, DRAWER, release=True)]
    info, params, rollout, sim = floating_hand(hand.model_dir), ArticulationParams(), RolloutParams(), SimParams()
    items = [articulation_item(Trajectory.coerce(t), o, info.num_actuated, info.name, params, rollout)
             for t, o in zip(trajs, [lid, drawer])]
    batch = get_backend(backend).articulation_rollouts(hand.model_dir, items, rollout, sim)
    assert [o.joint_type for o in batch] == ["revolute", "prismatic"]
    alone = get_backend(backend).articulation_rollouts(hand.model_dir, [items[1]], rollout, sim)
    assert _fields(alone[0]) == _fields(batch[1])


# -- bad input ----------------------------------------------------------------------------------
def test_bad_inputs_name_the_problem(simulator, hand, folders, tmp_path):
    drawer = placed(folders, DRAWER)
    good = scripted_opening(hand, drawer, DRAWER)
    nan = good.frames.copy()
    nan[5, 8] = np.nan
    with pytest.raises(ValueError, match=r"trajectory 1: 1 non-finite values in frames \(first at frame 5, column 8\)"):
        simulate_articulation(hand.model_dir, [good, Trajectory(nan, 21)], drawer)
    with pytest.raises(ValueError, match=r"13 columns, expected 6 \+ 6 = 12"):
        rollout_articulation(simulator, Trajectory(np.zeros((4, 13), np.float32), 0), drawer)
    with pytest.raises(ValueError, match="key_frame 52 is outside the 52 frames"):
        rollout_articulation(simulator, Trajectory(good.frames, 52), drawer)
    with pytest.raises(FileNotFoundError, match=r"articulated object 'nope': folder .*nope does not exist"):
        rollout_articulation(simulator, good, ArticulatedSimObject.on_table(tmp_path / "nope"))
    with pytest.raises(FileNotFoundError, match=r"nope does not exist"):  # checked before any rollout
        simulate_articulation(hand.model_dir, [good, good], [drawer, ArticulatedSimObject.on_table(tmp_path / "nope")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty/articulation\.json: articulated-object metadata not found"):
        rollout_articulation(simulator, good, ArticulatedSimObject.on_table(tmp_path / "empty"))
    broken = tmp_path / "broken"
    shutil.copytree(folders["drawer"], broken)
    (broken / "mobility.urdf").unlink()
    with pytest.raises(FileNotFoundError, match=r"files listed but missing: \['mobility\.urdf'\]"):
        rollout_articulation(simulator, good, ArticulatedSimObject.on_table(broken))
    with pytest.raises(ValueError, match=r"joint_value 0\.5 of joint 'drawer_slide' is outside its range \[0\.0, 0\.2"):
        rollout_articulation(simulator, good, placed(folders, DRAWER, joint_value=0.5))
    with pytest.raises(ValueError, match="not a proper rotation"):
        rollout_articulation(simulator, good, ArticulatedSimObject(folders["drawer"], np.diag([1.0, 1.0, -1.0, 1.0])))
    with pytest.raises(TypeError, match="must be an ArticulatedSimObject, got SimObject"):
        rollout_articulation(simulator, good, SimObject((np.eye(4)[:, :3],), np.eye(4)))
    with pytest.raises(ValueError, match="2 trajectories but 3 objects"):
        simulate_articulation(hand.model_dir, [good, good], [drawer] * 3)
    with pytest.raises(ValueError, match="count_fingers_by"):
        ArticulationParams(count_fingers_by="finger")
    with pytest.raises(ValueError, match="open_rad"):
        ArticulationParams(open_rad=0.0)


# -- task logic (no physics) --------------------------------------------------------------------
FINGER_OF = {"index_1": "index_tip", "index_2": "index_tip", "thumb_1": "thumb_tip"}


def _obs(values=(0.0, 0.3, 0.6), final=("index_1", "thumb_1"), touched=("index_1", "thumb_1"), joint_type="revolute",
         sign=1, closed=0.0, open_target=0.5, lower=0.0, upper=2.0, **kw) -> ArticulationObservation:
    """A synthetic observation: the joint went through ``values``, these links touching the moving link."""
    base = dict(
        object_name="o", moving_link="lid", joint_name="hinge", joint_type=joint_type, opening_sign=sign,
        closed=closed, open_target=open_target, lower=lower, upper=upper, joint_values=np.asarray(values, np.float64),
        key_frame_joint_value=None, start_penetration_m=0.0, start_penetrating_links=[], touched_links=sorted(touched),
        final_contact_links=sorted(final), touched_other_links=[], max_link_speed_m_s=0.2, unstable=None,
        frames_run=len(values) - 1, steps_run=4 * (len(values) - 1), sim_seconds=0.04 * (len(values) - 1),
        wall_seconds=0.1,
    )
    return ArticulationObservation(**{**base, **kw})


def test_articulation_verdict_rules():
    p = ArticulationParams()
    v = lambda o, params=p: articulation_verdict(o, params, FINGER_OF)
    assert v(_obs()) == (True, "ok")
    assert v(_obs(values=(0.0, 0.5))) == (True, "ok")  # exactly the required 0.5 rad
    assert v(_obs(values=(0.0, 0.6, 0.4999))) == (False, "not_opened")  # the end counts, not the best frame
    assert v(_obs(values=(0.0, -0.6))) == (False, "not_opened")  # the wrong way
    assert v(_obs(values=(0.0, -0.6), sign=-1, lower=-2.0, upper=0.0, open_target=-0.5)) == (True, "ok")
    assert v(_obs(values=(0.2, 0.6))) == (False, "not_opened")  # measured from the start value
    assert v(_obs(final=("index_1",))) == (False, "few_fingers")
    assert v(_obs(final=("index_1", "palm"))) == (False, "few_fingers")
    assert v(_obs(final=("index_1", "index_2"))) == (True, "ok")
    assert v(_obs(final=("index_1", "index_2")), ArticulationParams(count_fingers_by="chain")) == (False, "few_fingers")
    assert v(_obs(touched=("palm",), final=("palm",))) == (False, "never_touched")
    assert v(_obs(touched=("palm",), final=("palm",), values=(0.0, 0.0))) == (False, "never_touched")
    assert v(_obs(unstable="frame 3: non-finite")) == (False, "unstable")
    assert v(_obs(start_penetrating_links=["palm"], unstable="x")) == (False, "penetration_at_start")
    # prismatic: min(open_m, open_target - closed)
    drawer = dict(joint_type="prismatic", open_target=0.1, upper=0.3)
    assert v(_obs(values=(0.0, 0.1), **drawer)) == (True, "ok")
    assert v(_obs(values=(0.0, 0.099), **drawer)) == (False, "not_opened")
    short = dict(joint_type="prismatic", open_target=0.06, upper=0.075)  # 80% of a 7.5 cm travel
    assert v(_obs(values=(0.0, 0.061), **short)) == (True, "ok")
    assert opening_of(_obs(values=(0.1, -0.3, -0.2), sign=-1)) == pytest.approx((0.3, 0.4))


def test_required_opening():
    p = ArticulationParams()
    assert required_opening("revolute", 0.0, 0.5, 0.0, 1.8, 1, p) == 0.5
    assert required_opening("revolute", 0.0, 0.3, 0.0, 0.3, 1, p) == 0.3  # the joint's range is shorter
    assert required_opening("revolute", 0.0, -0.5, -1.5, 0.0, -1, ArticulationParams(open_rad=0.8)) == 0.8
    assert required_opening("prismatic", 0.0, 0.1, 0.0, 0.2, 1, p) == 0.1
    assert required_opening("prismatic", 0.0, 0.064, 0.0, 0.08, 1, p) == 0.064
    assert required_opening("prismatic", 0.0, 0.1, 0.0, 0.2, 1, ArticulationParams(open_m=0.05)) == 0.05
    with pytest.raises(ValueError, match="'continuous'"):
        required_opening("continuous", 0.0, 0.5, 0.0, 1.0, 1, p)


def test_articulation_targets_hold_and_params_from_config():
    frames = np.arange(3 * 8, dtype=np.float64).reshape(3, 8)
    targets = articulation_targets(frames, ArticulationParams(), 25.0)
    assert targets.shape == (11, 8) and np.array_equal(targets[:3], frames) and np.all(targets[3:] == frames[-1])
    p = ArticulationParams.from_config({"open_rad": 0.6, "hold_time_s": 1.0, "unrelated": 1})
    assert (p.open_rad, p.hold_time_s, p.open_m, p.min_contact_fingers) == (0.6, 1.0, 0.1, 2)
