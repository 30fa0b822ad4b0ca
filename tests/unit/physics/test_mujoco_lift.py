"""The lift task on the mujoco backend: the engine-independent claims of test_sapien_lift.py on the
same scripted Inspire lift (a good lift succeeds, an open hand never touches, a hand that opens
during the lift drops the object, a hand inside the object is a penetration at the start, the
rollout is deterministic). SAPIEN-specific tests (parsed-URDF reuse, PhysX scene history, the
hand reach bound of SAPIEN shapes, the asset object at its SAPIEN stable pose) stay there."""

from __future__ import annotations

import numpy as np
import pytest
from test_sapien_lift import LIFT_M, _fields, cylinder, hand, scripted_lift  # noqa: F401 (fixture)

pytest.importorskip("mujoco")

from dexdata.physics import LiftParams, RolloutParams, Trajectory  # noqa: E402
from dexdata.physics.mujoco import MujocoRollout  # noqa: E402
from dexdata.physics.batch import lift_item  # noqa: E402
from dexdata.physics.tasks import lift_result  # noqa: E402

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def simulator(hand) -> MujocoRollout:
    return MujocoRollout(hand.model_dir)


def _lift(simulator, traj, obj, params=None):
    params = params or LiftParams()
    item = lift_item(traj, obj, simulator.num_actuated, simulator.spec.name, params, simulator.params)
    obs = simulator.run(item.targets, item.obj, item.key_frame, item.base_pose_world, item.stop_below_rise_m)
    return lift_result(obs, traj, params, simulator.finger_of)


def test_scripted_lift_succeeds(simulator, hand):
    obj = cylinder()
    r = _lift(simulator, scripted_lift(hand, obj), obj)
    assert r.success and r.failure_reason == "ok", r
    assert LIFT_M - 0.03 < r.lift_height_m < LIFT_M + 0.06  # MuJoCo: ~0.49 m (the cylinder rises in the grasp)
    assert r.num_contact_fingers >= 2 and set(r.contact_fingers) <= simulator.finger_links
    assert r.start_penetration_m < 1e-3 and r.detail == ""
    assert abs(np.linalg.norm(r.final_object_quat_wxyz) - 1.0) < 1e-6 and r.final_object_quat_wxyz[0] >= 0


def test_open_hand_away_from_the_object_never_touches(simulator, hand):
    obj = cylinder()
    r = _lift(simulator, scripted_lift(hand, obj, standoff_m=0.12, close=False), obj)
    assert r.failure_reason == "never_touched" and r.contact_fingers == []


def test_hand_opening_during_the_lift_drops(simulator, hand):
    obj = cylinder()
    r = _lift(simulator, scripted_lift(hand, obj, open_at_lift_frame=8), obj)
    assert r.failure_reason == "dropped", r


def test_hand_inside_the_object_is_penetration_at_start(simulator, hand):
    obj = cylinder()
    traj = scripted_lift(hand, obj, axis_root_m=[0.0, 0.105, 0.0])  # palm through the cylinder axis
    r = _lift(simulator, Trajectory(traj.frames[16:], 15), obj)  # start at the key pose
    assert r.failure_reason == "penetration_at_start", r
    assert r.start_penetration_m > RolloutParams().start_penetration_tol_m
    assert simulator.spec.palm_link in r.detail
    assert r.sim_seconds == pytest.approx(0.01)  # stopped after the first step


def test_object_speed_limit_labels_unstable(hand):
    obj = cylinder()
    sim = MujocoRollout(hand.model_dir, RolloutParams(max_object_speed_m_s=0.1))
    r = _lift(sim, scripted_lift(hand, obj), obj)  # lifting moves the object at ~0.35 m/s
    assert r.failure_reason == "unstable" and "object speed" in r.detail and r.sim_seconds < 3.0


def test_rollouts_are_deterministic_and_independent_of_history(simulator, hand):
    obj, other = cylinder(), cylinder(radius_m=0.02, height_m=0.09, name="other")
    lift, drop = scripted_lift(hand, obj), scripted_lift(hand, obj, open_at_lift_frame=8)
    fresh = _lift(MujocoRollout(hand.model_dir), lift, obj)
    first_drop = _lift(simulator, drop, obj)
    _lift(simulator, scripted_lift(hand, other), other)  # another object's model in between
    assert _fields(_lift(simulator, lift, obj)) == _fields(fresh)
    assert _fields(_lift(simulator, drop, obj)) == _fields(first_drop)
    assert "decided" in first_drop.detail
