"""The articulation task on the mjwarp backend (MuJoCo Warp, here on warp's CPU device): one
MuJoCo Warp model per articulated object version, the items of that version its worlds (the
bookkeeping, checked without stepping), and the scripted openings of test_mujoco_articulation.py
(drawer, lid, door, a released drawer) giving MuJoCo C's labels and openings.

Stepping MuJoCo Warp on a CPU is slow (an opening is 3,840 MuJoCo steps; the first run also
compiles the kernels), so the test that steps is ``slow`` (``-m slow``).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from test_sapien_articulation import (  # noqa: F401 (fixtures)
    DOOR, DRAWER, LID, _fields, folders, hand, placed, scripted_opening,
)

pytest.importorskip("mujoco_warp")

from dexdata.physics import ArticulatedSimObject, ArticulationParams, RolloutParams, SimParams, Trajectory  # noqa: E402
from dexdata.physics import floating_hand  # noqa: E402
from dexdata.physics.batch import articulation_item  # noqa: E402
from dexdata.physics.mjwarp import MjwarpBackend  # noqa: E402
from dexdata.physics.mjwarp.articulated import model_groups, posed_fields  # noqa: E402
from dexdata.physics.mjwarp.worlds import static_geom_poses  # noqa: E402
from dexdata.physics.mjwarp.lift import Buffers  # noqa: E402
from dexdata.physics.mujoco import MujocoBackend  # noqa: E402
from dexdata.physics.mujoco import model as mjm  # noqa: E402
from dexdata.physics.tasks import articulation_result  # noqa: E402
from dexdata.physics.types import ArticulationItem  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

pytestmark = pytest.mark.physics
WORLDS = 8


def _backend(**kw) -> MjwarpBackend:
    return MjwarpBackend(device="cpu", worlds_per_call=WORLDS, **kw)


def _items(hand, trajs, objs):
    info, params, rollout = floating_hand(hand.model_dir), ArticulationParams(), RolloutParams()
    return info, [articulation_item(Trajectory.coerce(t), o, info.num_actuated, info.name, params, rollout)
                  for t, o in zip(trajs, objs)]


# -- fast: no stepping ----------------------------------------------------------------------------
def test_one_model_per_object_version_and_each_world_posed(hand, folders, tmp_path):
    """Items of one object folder share a model whatever their pose; another folder (a copy of the
    drawer too) is another model; each world's hand base and object root are its item's."""
    drawer, lid = placed(folders, DRAWER), placed(folders, LID)
    moved = ArticulatedSimObject.on_table(folders["drawer"], x_m=0.05, yaw_rad=0.3)
    copy = tmp_path / "drawer-copy"
    shutil.copytree(folders["drawer"], copy)
    copied = ArticulatedSimObject.on_table(copy, yaw_rad=np.pi / 2)
    trajs = [scripted_opening(hand, o, g) for o, g in ((drawer, DRAWER), (lid, LID), (moved, DRAWER),
                                                      (copied, DRAWER))]
    _, items = _items(hand, trajs, [drawer, lid, moved, copied])
    worlds = _backend().articulation_worlds(hand.model_dir, RolloutParams(), SimParams())
    checked = [worlds.check(it, i) for i, it in enumerate(items)]
    assert model_groups(checked) == [[0, 2], [1], [3]]
    c = worlds.sim.compiled_articulated(drawer, checked[0].meta)
    bases = [checked[i].base_world for i in (0, 2)]
    fields = posed_fields(c.model, c.base_body, c.root_body, bases, [drawer.pose_world, moved.pose_world], WORLDS)
    assert fields["body_pos"].shape == (WORLDS, c.model.nbody, 3) and fields["body_quat"].shape[:2] == (WORLDS,
                                                                                                         c.model.nbody)
    for w, (base, obj) in enumerate([(bases[0], drawer), (bases[1], moved), (bases[1], moved)]):  # w 2: padding
        for body, pose in ((c.base_body, base), (c.root_body, obj.pose_world)):
            pos, quat = mjm.pose_to_pos_quat(np.asarray(pose, np.float64))
            np.testing.assert_allclose(fields["body_pos"][w, body], pos)
            np.testing.assert_allclose(fields["body_quat"][w, body], quat)
        others = [b for b in range(c.model.nbody) if b not in (c.base_body, c.root_body)]
        np.testing.assert_array_equal(fields["body_pos"][w, others], c.model.body_pos[others])
    assert not np.allclose(fields["body_pos"][0, c.root_body], fields["body_pos"][1, c.root_body])
    # MuJoCo Warp poses the geoms welded to the world once for all worlds: they are posed per world
    static, pos, mat = static_geom_poses(c.model, fields, 2)
    m = c.model
    root_geoms = np.nonzero(m.geom_bodyid == c.root_body)[0]
    table = m.geom(mjm.TABLE_NAME).id
    assert set(root_geoms) < set(static) and table in static
    for w, obj in enumerate([drawer, moved]):
        pose = np.asarray(obj.pose_world, np.float64)
        for k, g in enumerate(static):
            if g in root_geoms:  # the root at the identity in the model: the geom's local pose moved
                local = Rotation.from_quat(m.geom_quat[g], scalar_first=True).as_matrix()
                np.testing.assert_allclose(pos[w, k], pose[:3, :3] @ m.geom_pos[g] + pose[:3, 3], atol=1e-12)
                np.testing.assert_allclose(mat[w, k], pose[:3, :3] @ local, atol=1e-12)
    t = list(static).index(table)
    np.testing.assert_allclose(pos[0, t], pos[1, t])
    with pytest.raises(ValueError, match="share one object version"):
        worlds.run([(items[0], checked[0]), (items[1], checked[1])], Buffers(96, 512))


def test_bad_articulation_items_raise_before_anything_runs(hand, folders, tmp_path):
    drawer = placed(folders, DRAWER)
    _, (good,) = _items(hand, [scripted_opening(hand, drawer, DRAWER)], [drawer])
    backend, rollout, sim = _backend(), RolloutParams(), SimParams()
    gone = ArticulatedSimObject.on_table(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match=r"articulation item 1: articulated object 'nope': folder"):
        backend.articulation_rollouts(hand.model_dir, [good, ArticulationItem(good.targets, gone)], rollout, sim)
    wide = ArticulationItem(np.zeros((4, good.targets.shape[1] + 1)), drawer)
    with pytest.raises(ValueError, match="articulation item 1: targets must be"):
        backend.articulation_rollouts(hand.model_dir, [good, wide], rollout, sim)
    with pytest.raises(ValueError, match="articulation item 0: key_frame 9 is outside the 4 frames"):
        backend.articulation_rollouts(hand.model_dir, [ArticulationItem(good.targets[:4], drawer, 9)], rollout, sim)


# -- slow: real MuJoCo Warp ---------------------------------------------------------------------
@pytest.mark.slow
def test_scripted_openings_agree_with_mujoco_c(hand, folders):
    """The drawer pull and the released drawer (one model, two worlds), the lid and the door: the
    labels and the opening of the MuJoCo C backend (float32 over 3,840 MuJoCo steps)."""
    drawer, lid, door = placed(folders, DRAWER), placed(folders, LID), placed(folders, DOOR)
    trajs = [scripted_opening(hand, drawer, DRAWER), scripted_opening(hand, lid, LID),
             scripted_opening(hand, door, DOOR), scripted_opening(hand, drawer, DRAWER, release=True)]
    info, items = _items(hand, trajs, [drawer, lid, door, drawer])
    rollout, sim, params = RolloutParams(), SimParams(), ArticulationParams()
    gpu = _backend().articulation_rollouts(hand.model_dir, items, rollout, sim)
    cpu = MujocoBackend().articulation_rollouts(hand.model_dir, items, rollout, sim)
    got = [articulation_result(o, t, params, info.finger_of) for o, t in zip(gpu, trajs)]
    want = [articulation_result(o, t, params, info.finger_of) for o, t in zip(cpu, trajs)]
    print("mjwarp (cpu) / mujoco s per rollout:", [(round(a.wall_seconds, 2), round(b.wall_seconds, 2))
                                                   for a, b in zip(gpu, cpu)])
    print("openings mjwarp / mujoco:", [(a.opening, b.opening) for a, b in zip(got, want)])
    assert [r.failure_reason for r in got] == [r.failure_reason for r in want] == ["ok", "ok", "ok", "not_opened"]
    assert [r.success for r in got] == [r.success for r in want]
    for a, b, oa, ob, tol in zip(got, want, gpu, cpu, (5e-3, 1e-2, 1e-2, 5e-3)):
        assert abs(a.opening - b.opening) < tol, (a.opening, b.opening)
        assert a.joint_type == b.joint_type and a.moving_link == b.moving_link
        assert len(a.joint_values) == len(b.joint_values) and oa.frames_run == ob.frames_run
        assert oa.steps_run == ob.steps_run and a.sim_seconds == pytest.approx(b.sim_seconds)
        assert oa.start_penetrating_links == ob.start_penetrating_links == [] and oa.unstable is None
        assert a.touched_other_links == b.touched_other_links, (a.object_name, a.touched_other_links)
        assert abs(a.key_frame_opening - b.key_frame_opening) < tol
        assert abs(a.max_link_speed_m_s - b.max_link_speed_m_s) < 0.05
    assert got[0].num_contact_fingers >= 2 and set(got[0].contact_fingers) <= set(info.finger_of)
    alone = _backend().articulation_rollouts(hand.model_dir, [items[3]], rollout, sim)[0]
    assert _fields(alone) == _fields(gpu[3])  # a world does not depend on the other worlds of its call
    print("contact fingers mjwarp / mujoco:", [(a.contact_fingers, b.contact_fingers) for a, b in zip(got, want)])
    assert [a.contact_fingers for a in got] == [b.contact_fingers for b in want]
