"""The mjwarp backend (MuJoCo Warp, here on warp's CPU device): the same labels as the mujoco
backend on test_mujoco_lift.py's scripted Inspire lifts, a world's result independent of the other
worlds of its call (objects of different part counts in one model), a full contact buffer
labelled ``unstable`` (never a silent label), bad items refused before anything runs.

Stepping MuJoCo Warp on a CPU is slow (~20 ms a MuJoCo step and world on 2 cores; the first run
also compiles its kernels, ~2 min), so every test that steps is ``slow`` (``-m slow``).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from test_sapien_lift import cylinder, hand, scripted_lift  # noqa: F401 (fixture)

pytest.importorskip("mujoco_warp")

from dexdata.physics import LiftParams, RolloutParams, SimObject, SimParams, Trajectory, floating_hand  # noqa: E402
from dexdata.physics.batch import lift_item  # noqa: E402
from dexdata.physics.mjwarp import MjwarpBackend  # noqa: E402
from dexdata.physics.mjwarp.lift import OVERFLOW_PREFIX  # noqa: E402
from dexdata.physics.mujoco import MujocoBackend  # noqa: E402
from dexdata.physics.tasks import lift_result  # noqa: E402
from dexdata.physics.types import LiftItem  # noqa: E402

pytestmark = pytest.mark.physics
WORLDS = 8  # one fixed batch dimension for every test: the kernels compile once


def _backend(**kw) -> MjwarpBackend:
    return MjwarpBackend(device="cpu", worlds_per_call=WORLDS, **kw)


def _items(hand, trajs, objs, params=None, rollout=None):
    info = floating_hand(hand.model_dir)
    params, rollout = params or LiftParams(), rollout or RolloutParams()
    return info, [lift_item(Trajectory.coerce(t), o, info.num_actuated, info.name, params, rollout)
                  for t, o in zip(trajs, objs)]


def two_part_box(x_m: float = 0.0, name: str = "two boxes") -> SimObject:
    """Two 4 x 3 x 10 cm boxes side by side (two convex parts), standing on the table."""
    a = trimesh.creation.box((0.02, 0.03, 0.10)).vertices + [-0.01, 0.0, 0.0]
    b = trimesh.creation.box((0.02, 0.03, 0.10)).vertices + [0.01, 0.0, 0.0]
    return SimObject.from_pos_quat([a, b], [x_m, 0.0, 0.05], [1.0, 0.0, 0.0, 0.0], name)


def _short(item: LiftItem, frames: int) -> LiftItem:
    """The item's first ``frames`` control frames (no early stop)."""
    return LiftItem(item.targets[:frames], item.obj, min(item.key_frame, frames - 1), item.base_pose_world, None)


# -- fast: no stepping ----------------------------------------------------------------------------
def test_bad_items_raise_before_anything_runs(hand):
    obj = cylinder()
    info, (good,) = _items(hand, [scripted_lift(hand, obj)], [obj])
    backend = _backend()
    wide = LiftItem(np.zeros((4, good.targets.shape[1] + 1)), obj)
    with pytest.raises(ValueError, match="lift item 1: targets must be"):
        backend.lift_rollouts(hand.model_dir, [good, wide], RolloutParams(), SimParams())
    many = SimObject(tuple(trimesh.creation.box((0.01, 0.01, 0.01)).vertices + [0.02 * i, 0, 0] for i in range(3)),
                     obj.pose_world, "three parts")
    with pytest.raises(ValueError, match="3 convex parts, more than the backend's object_slots 2"):
        _backend(object_slots=2).lift_rollouts(hand.model_dir, [_short(good, 2), LiftItem(good.targets[:2], many)],
                                               RolloutParams(), SimParams())
    with pytest.raises(ValueError, match="key_frame 9"):
        backend.lift_rollouts(hand.model_dir, [LiftItem(good.targets[:4], obj, 9)], RolloutParams(), SimParams())


# -- slow: real MuJoCo Warp ---------------------------------------------------------------------
@pytest.mark.slow
def test_labels_and_com_agree_with_the_mujoco_backend(hand):
    """One call of four worlds (of different lengths: the penetration item starts at the key
    pose): the lift, the open hand, the hand opening during the lift, the hand in the object."""
    obj = cylinder()
    inside = scripted_lift(hand, obj, axis_root_m=[0.0, 0.105, 0.0])
    trajs = [scripted_lift(hand, obj), scripted_lift(hand, obj, standoff_m=0.12, close=False),
             scripted_lift(hand, obj, open_at_lift_frame=8), Trajectory(inside.frames[16:], 15)]
    params, rollout, sim = LiftParams(), RolloutParams(), SimParams()
    info, items = _items(hand, trajs, [obj] * 4, params, rollout)
    gpu = _backend().lift_rollouts(hand.model_dir, items, rollout, sim)
    cpu = MujocoBackend().lift_rollouts(hand.model_dir, items, rollout, sim)
    labels = [lift_result(o, t, params, info.finger_of) for o, t in zip(gpu, trajs)]
    want = [lift_result(o, t, params, info.finger_of) for o, t in zip(cpu, trajs)]
    assert [r.failure_reason for r in labels] == [r.failure_reason for r in want] == \
        ["ok", "never_touched", "dropped", "penetration_at_start"]
    assert all(o.stopped_early is None for o in gpu)
    np.testing.assert_allclose(gpu[0].final_com_world_m, cpu[0].final_com_world_m, atol=0.01)  # float32, 5000 steps
    np.testing.assert_allclose(gpu[0].key_frame_com_world_m, cpu[0].key_frame_com_world_m, atol=0.005)
    np.testing.assert_allclose(gpu[1].final_com_world_m, cpu[1].final_com_world_m, atol=1e-4)
    assert abs(labels[0].lift_height_m - want[0].lift_height_m) < 0.01
    assert labels[0].num_contact_fingers >= 2
    assert gpu[0].frames_run == cpu[0].frames_run == len(items[0].targets)
    assert gpu[0].steps_run == cpu[0].steps_run and gpu[0].sim_seconds == pytest.approx(cpu[0].sim_seconds)
    assert gpu[3].start_penetrating_links == cpu[3].start_penetrating_links
    assert gpu[3].start_penetration_m == pytest.approx(cpu[3].start_penetration_m, abs=1e-3)
    assert gpu[3].steps_run == 1 and gpu[3].frames_run == 1
    assert gpu[1].touched_links == [] and set(gpu[0].touched_links) >= set(gpu[0].final_contact_links)


@pytest.mark.slow
def test_a_world_does_not_depend_on_the_other_worlds(hand):
    """The approach and close (32 frames) of one cylinder alone, and inside a call with a two-part
    object (another mesh slot count) and an open hand: the same observation."""
    obj, boxes = cylinder(), two_part_box()
    trajs = [scripted_lift(hand, boxes), scripted_lift(hand, obj), scripted_lift(hand, obj, standoff_m=0.12,
                                                                                close=False)]
    _, items = _items(hand, trajs, [boxes, obj, obj])
    items = [_short(it, 32) for it in items]
    rollout, sim = RolloutParams(), SimParams()
    backend = _backend()
    batch = backend.lift_rollouts(hand.model_dir, items, rollout, sim)
    alone = backend.lift_rollouts(hand.model_dir, [items[1]], rollout, sim)[0]
    assert batch[1].touched_links and batch[0].touched_links and batch[2].touched_links == []
    for name in ("touched_links", "final_contact_links", "start_penetrating_links", "unstable", "frames_run",
                 "steps_run"):
        assert getattr(alone, name) == getattr(batch[1], name), name
    for name in ("final_com_world_m", "key_frame_com_world_m", "final_object_quat_wxyz"):
        np.testing.assert_allclose(getattr(alone, name), getattr(batch[1], name), atol=1e-5, err_msg=name)


@pytest.mark.slow
def test_a_full_contact_buffer_is_unstable_never_a_label(hand):
    obj = cylinder()
    params = LiftParams()
    info, items = _items(hand, [scripted_lift(hand, obj)] * 2, [obj, obj], params)
    items = [_short(it, 3) for it in items]
    obs = _backend(naconmax_per_world=1, overflow_retries=0).lift_rollouts(hand.model_dir, items, RolloutParams(),
                                                                             SimParams())
    for o in obs:
        assert o.unstable is not None and o.unstable.startswith(OVERFLOW_PREFIX) and "naconmax" in o.unstable
        traj = Trajectory(np.zeros((3, items[0].targets.shape[1])), 2)
        r = lift_result(o, traj, params, info.finger_of)
        assert not r.success and r.failure_reason == "unstable"
    retried = _backend(naconmax_per_world=1, overflow_retries=4).lift_rollouts(hand.model_dir, items[:1],
                                                                                RolloutParams(), SimParams())
    assert retried[0].unstable is None  # 16 contacts per world are enough for the cylinder on the table
