"""The articulation task on the mujoco backend: the engine-independent claims of
test_sapien_articulation.py on the same scripted openings (a hooked drawer pull, a lid lifted on the
fingertips and a door swung the negative way open; fingers released before the pull, an open hand
and a dropped lid do not; a hand inside the object is a penetration at the start; the link speed
limit; determinism). SAPIEN-specific tests (parsed-URDF reuse, PhysX scene history) stay there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_sapien_articulation import (  # noqa: F401 (fixtures)
    DOOR, DRAWER, LID, Trajectory, _fields, far_away, folders, hand, placed, scripted_opening,
)

pytest.importorskip("mujoco")

from dexdata.physics import ArticulationParams, RolloutParams  # noqa: E402
from dexdata.physics.mujoco import MujocoRollout  # noqa: E402
from dexdata.physics.sapien import rollout_articulation  # noqa: E402 (engine-neutral: item -> run_articulated -> verdict)
from dexdata.physics.tasks import articulation_targets  # noqa: E402

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def simulator(hand) -> MujocoRollout:
    return MujocoRollout(hand.model_dir)


def test_scripted_openings_open(simulator, hand, folders):
    drawer = rollout_articulation(simulator, scripted_opening(hand, placed(folders, DRAWER), DRAWER),
                                  placed(folders, DRAWER))
    assert drawer.success and drawer.failure_reason == "ok", drawer
    assert (drawer.joint_type, drawer.moving_link) == ("prismatic", "drawer")
    assert 0.13 < drawer.opening < 0.17 and drawer.start_joint_value == 0.0  # SAPIEN: 0.156 m
    assert drawer.num_contact_fingers >= 2 and set(drawer.contact_fingers) <= simulator.finger_links
    assert drawer.touched_other_links == [] and drawer.start_penetration_m < 1e-3 and drawer.max_link_speed_m_s < 1.0
    assert len(drawer.joint_values) == 52 + 8 + 1 and drawer.sim_seconds == pytest.approx(60 * 4 * 0.01)
    # the lid's script ends with two fingertips 0.1 mm below the lid (impratio 10): MuJoCo (margin 0) counts
    # only overlapping shapes as touching, SAPIEN anything within 0.5 mm; a 2 mm withdraw settles them on
    # it (SAPIEN ok with it too; docs/simulate.md, "MuJoCo C against SAPIEN on articulation")
    lid = rollout_articulation(simulator, scripted_opening(hand, placed(folders, LID), LID, withdraw_m=0.002),
                               placed(folders, LID))
    assert lid.success and lid.joint_type == "revolute" and 0.55 < lid.opening < 0.75, lid  # SAPIEN: 0.68 rad
    door = rollout_articulation(simulator, scripted_opening(hand, placed(folders, DOOR), DOOR), placed(folders, DOOR))
    assert door.success and door.final_joint_value < -0.6 and 0.6 < door.opening < 0.9, door  # SAPIEN: 0.78-0.81


def test_failed_openings_fail_for_their_reason(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    released = rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER, release=True), obj)
    assert not released.success and released.failure_reason == "not_opened", released
    assert released.touched_fingers and abs(released.opening) < 0.005
    open_grip = dataclasses.replace(DRAWER, hook=False)
    never = rollout_articulation(simulator, scripted_opening(hand, obj, open_grip), obj)
    assert not never.success and never.failure_reason == "never_touched", never
    lid = placed(folders, LID)
    dropped = rollout_articulation(simulator, scripted_opening(hand, lid, LID, withdraw_m=0.05), lid)
    assert not dropped.success and dropped.failure_reason == "not_opened", dropped
    assert dropped.opening_max > 0.5 and dropped.opening < 0.05


def test_hand_inside_the_object_is_penetration_at_start(simulator, hand, folders):
    obj = placed(folders, DRAWER)
    traj = scripted_opening(hand, obj, DRAWER, handle_root_m=[-0.004, 0.06, 0.0])  # the bar through the palm
    r = rollout_articulation(simulator, Trajectory(traj.frames[9:], 12), obj)
    assert not r.success and r.failure_reason == "penetration_at_start", r
    assert r.start_penetration_m > RolloutParams().start_penetration_tol_m
    assert simulator.spec.palm_link in r.detail and r.sim_seconds == pytest.approx(0.01)
    assert len(r.joint_values) == 1 and np.isnan(r.key_frame_opening)


def test_link_speed_limit_labels_unstable(hand, folders):
    obj = placed(folders, DRAWER)
    sim = MujocoRollout(hand.model_dir, RolloutParams(max_object_speed_m_s=0.05))
    r = rollout_articulation(sim, scripted_opening(hand, obj, DRAWER), obj)  # the pull moves it at ~0.13 m/s
    assert not r.success and r.failure_reason == "unstable"
    assert "object link 'drawer' speed" in r.detail and r.sim_seconds < 1.5


def test_start_joint_value_and_determinism(simulator, hand, folders):
    from dexdata.objects.articulated import read_articulation

    obj = placed(folders, DRAWER)
    inter = read_articulation(obj.folder)["interactable"]
    partly = placed(folders, DRAWER, joint_value=inter["open_target"])
    obs = simulator.run_articulated(articulation_targets(far_away(hand, 1).frames, ArticulationParams(), 25.0), partly)
    assert obs.start_joint_value == pytest.approx(inter["open_target"], abs=1e-6)
    pull = scripted_opening(hand, obj, DRAWER)
    first = rollout_articulation(simulator, pull, obj)
    rollout_articulation(simulator, scripted_opening(hand, placed(folders, LID), LID), placed(folders, LID))
    again = rollout_articulation(MujocoRollout(hand.model_dir), pull, obj)
    assert _fields(first) == _fields(again)


def test_a_malformed_object_urdf_names_the_file(simulator, hand, folders, tmp_path):
    import shutil

    from dexdata.physics.mujoco.model import UrdfError

    broken = tmp_path / "drawer-broken"
    shutil.copytree(folders["drawer"], broken)
    (broken / "mobility.urdf").write_text("<robot><link name='carcass'>")  # truncated XML
    obj = placed({"drawer": broken}, DRAWER)
    with pytest.raises(UrdfError, match=r"mobility\.urdf: not valid XML"):
        rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj)
    shutil.rmtree(broken / "meshes" / "drawer")
    shutil.copy(folders["drawer"] / "mobility.urdf", broken / "mobility.urdf")
    with pytest.raises((UrdfError, FileNotFoundError), match=r"convex_000\.obj"):
        rollout_articulation(simulator, scripted_opening(hand, obj, DRAWER), obj)
