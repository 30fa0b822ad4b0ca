"""The physics registry and the batched backend protocol (:mod:`dexdata.physics`), over every
registered backend: results come back in the items' order, and a rollout in a batch of one equals
the same item inside a larger batch (the articulation case is in test_sapien_articulation.py, with
its scripted hand)."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from test_sapien_lift import _fields, cylinder, hand, scripted_lift  # noqa: F401 (fixture)

from dexdata import physics
from dexdata.physics import (
    LiftParams,
    PhysicsBackend,
    RolloutParams,
    SettleItem,
    SimParams,
    StableParams,
    Trajectory,
    available_backends,
    floating_hand,
    get_backend,
    register_backend,
)
from dexdata.physics.batch import lift_item

pytestmark = pytest.mark.physics

SRC = Path(physics.__file__).resolve().parents[2]  # the src folder


# -- registry -------------------------------------------------------------------------------------
def test_unknown_backend_names_itself_and_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown physics backend 'nope'.*known backends: .*sapien"):
        get_backend("nope")


def test_every_available_backend_implements_the_protocol(backend):
    instance = get_backend(backend)
    assert isinstance(instance, PhysicsBackend) and instance.name == backend
    assert get_backend(backend) is not instance  # a new instance per call: no hidden shared state


def test_registering_a_taken_name_warns_and_keeps_the_first():
    first = type(get_backend("sapien"))

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")

        @register_backend("sapien")
        class Other:
            pass

    assert any("already registered" in str(w.message) for w in caught)
    assert type(get_backend("sapien")) is first


def test_config_enum_lists_the_available_backends(repo_root):
    schema = yaml.safe_load((repo_root / "config" / "schema.yaml").read_text())
    prop = schema["properties"]["simulate"]["properties"]["backend"]
    assert sorted(prop["enum"]) == list(available_backends()) and prop["default"] == physics.DEFAULT_BACKEND
    require = schema["properties"]["simulate"]["properties"]["require"]
    assert sorted(require["items"]["enum"]) == list(available_backends()) and require["default"] == []


def test_engines_primary_first_each_once_and_the_deciding_ones():
    assert physics.engines_of("sapien", []) == ("sapien",)
    assert physics.engines_of("sapien", ["mujoco", "sapien", "mujoco"]) == ("sapien", "mujoco")
    assert physics.engines_of("mujoco", ["sapien"]) == ("mujoco", "sapien")
    assert physics.deciding_engines("sapien", []) == ("sapien",)
    assert physics.deciding_engines("sapien", ["mujoco", "mujoco"]) == ("mujoco",)
    from dexdata.physics.tasks import combined_success

    assert combined_success({"a": [True, True, False], "b": [True, False, True]}, ["a", "b"]) == [True, False, False]
    assert combined_success({"a": [True, True, False], "b": [True, False, True]}, ["b"]) == [True, False, True]
    with pytest.raises(ValueError, match="no verdicts of \\['c'\\]"):
        combined_success({"a": [True]}, ["a", "c"])


def test_importing_the_neutral_modules_imports_no_engine():
    code = ("import sys\n"
            "import dexdata.physics, dexdata.physics.tasks, dexdata.sim.stage, dexdata.sim.schema\n"
            "import dexdata.assets.stable, dexdata.metrics.grasps\n"
            "assert 'sapien' not in sys.modules, 'sapien imported'\n"
            "dexdata.physics.get_backend('sapien')\n"
            "assert 'sapien' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_only_the_sapien_backend_imports_sapien():
    offenders = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
                 if "import sapien" in p.read_text() and (SRC / "dexdata" / "physics" / "sapien") not in p.parents]
    assert offenders == []


def test_no_source_file_over_700_lines():
    long = {str(p.relative_to(SRC)): n for p in (SRC / "dexdata" / "physics").rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 700}
    long.update({str(p.relative_to(SRC)): n for p in (SRC / "dexdata" / "sim").rglob("*.py")
                 if (n := len(p.read_text().splitlines())) > 700})
    assert long == {}


# -- batch protocol -------------------------------------------------------------------------------
def test_lift_rollouts_keep_order_and_a_batch_of_one_is_the_same_rollout(hand, backend):
    obj, other = cylinder(), cylinder(x_m=0.01, radius_m=0.02, height_m=0.09, name="other")
    trajs = [scripted_lift(hand, obj), scripted_lift(hand, obj, standoff_m=0.12, close=False),
             scripted_lift(hand, other)]
    objs = [obj, obj, other]
    info, params, rollout, sim = floating_hand(hand.model_dir), LiftParams(), RolloutParams(), SimParams()
    items = [lift_item(Trajectory.coerce(t), o, info.num_actuated, info.name, params, rollout)
             for t, o in zip(trajs, objs)]
    physics_backend = get_backend(backend)
    batch = physics_backend.lift_rollouts(hand.model_dir, items, rollout, sim)
    assert len(batch) == 3
    assert batch[1].touched_links == [] and batch[0].touched_links  # the open hand is second
    for item, obs in zip(items[::-1], batch[::-1]):  # alone, in another order, in a new backend
        alone = get_backend(backend).lift_rollouts(hand.model_dir, [item], rollout, sim)
        assert _fields(alone[0]) == _fields(obs)


def test_settle_poses_keep_order_and_a_batch_of_one_is_the_same_settle(backend):
    box = trimesh.creation.box((0.08, 0.05, 0.03))
    flat = np.eye(4)
    flat[2, 3] = 0.015
    edge = np.eye(4)  # on its long edge, 40 degrees off the unstable equilibrium: it tips over
    edge[:3, :3] = trimesh.transformations.rotation_matrix(np.radians(40), [1, 0, 0])[:3, :3]
    edge[2, 3] = -trimesh.transform_points(box.vertices, edge)[:, 2].min()
    items = [SettleItem([box.vertices], edge), SettleItem([box.vertices], flat)]
    physics_backend = get_backend(backend)
    batch = physics_backend.settle_poses(items, StableParams(), SimParams())
    assert batch[1].translation_m < 1e-3 and batch[1].rotation_deg < 0.5  # flat rests
    assert batch[0].rotation_deg > StableParams().max_rotation_deg or batch[0].translation_m > 0.01  # edge falls
    assert physics_backend.settle_poses(items[1:], StableParams(), SimParams()) == batch[1:]


def test_a_mujoco_batch_fanned_over_processes_is_the_same_batch():
    """``MujocoBackend(workers=2)``: the batch runs in two spawned processes (contiguous chunks,
    the generic path of all four calls), and every result equals the one-process batch's, in item
    order."""
    pytest.importorskip("mujoco")
    from dexdata.physics.mujoco.backend import MIN_ITEMS_PER_WORKER

    box = trimesh.creation.box((0.08, 0.05, 0.03))
    items = []
    for i in range(2 * MIN_ITEMS_PER_WORKER):  # flat boxes and boxes on an edge, tilted more and more
        pose = np.eye(4)
        pose[:3, :3] = trimesh.transformations.rotation_matrix(np.radians(5 * i), [1, 0, 0])[:3, :3]
        pose[2, 3] = -trimesh.transform_points(box.vertices, pose)[:, 2].min()
        items.append(SettleItem([box.vertices], pose))
    one = get_backend("mujoco").settle_poses(items, StableParams(), SimParams())
    two = get_backend("mujoco", workers=2)._fan_out("settle_poses", items, StableParams(), SimParams())
    assert two is not None and two == one and len(set(one)) > 1  # fanned out; the tilts settle differently
    assert get_backend("mujoco", workers=2)._fan_out("settle_poses", items[:7], StableParams(), SimParams()) is None
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        get_backend("mujoco", workers=0)
