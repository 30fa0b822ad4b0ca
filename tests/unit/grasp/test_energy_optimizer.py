"""Grasp energy and annealing optimiser on a real hand (Inspire) and real objects."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from dexdata.grasp import schema as grasp_schema
from dexdata.grasp.energy import EnergyWeights, GraspEnergy, force_closure
from dexdata.grasp.hand import HandGeometry, matrix_to_rot6d, rot6d_to_matrix
from dexdata.grasp.init import InitParams, initial_poses
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.objects.items import shard_items, table_mesh
from dexdata.seed.stage import run_seed_shard
from dexdata.kernels.meshes import MeshBank

FAST = AnnealingParams(steps=150, annealing_period=2, stepsize_period=3)


def test_force_closure_known_cases():
    n = torch.tensor([[[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]]])
    x = -n * 0.05  # on a sphere, normals pointing out: antipodal pairs balance
    assert force_closure(x, n).item() == pytest.approx(0.0, abs=1e-7)
    same = torch.tensor([[[0, 0, 1.0]] * 4])
    assert force_closure(x, same).item() >= 4.0 - 1e-6


def test_rot6d_round_trip():
    from scipy.spatial.transform import Rotation

    r = torch.as_tensor(Rotation.random(16, random_state=0).as_matrix(), dtype=torch.float32)
    assert torch.allclose(rot6d_to_matrix(matrix_to_rot6d(r)), r, atol=1e-5)


@pytest.fixture(scope="module")
def setup(hand_assets, object_assets):
    hand = HandGeometry.load(hand_assets("inspire"), "cpu")
    work = object_assets()
    dirs = sorted((work / "assets" / "objects").iterdir())
    items = shard_items(dirs, [0.08], "table", 1)
    return hand, items, work, hand_assets("inspire")


def _energy(hand, items, n_per):
    bank = MeshBank.from_trimesh([it.mesh_world for it in items] + [table_mesh()], hand.device)
    obj = torch.arange(len(items), dtype=torch.int32).repeat_interleave(n_per)
    scene = torch.tensor([len(items)], dtype=torch.int32)
    origin = torch.as_tensor(np.stack([it.object_pos_world for it in items]), dtype=torch.float32)
    return GraspEnergy(hand, bank, obj, scene, origin.repeat_interleave(n_per, 0), EnergyWeights())


def _starts(hand, items, n_per, seed=0):
    starts = [initial_poses(hand, it.mesh_world.convex_hull, n_per, np.random.default_rng(seed + k),
                            InitParams(distance_lower_m=0.03, distance_upper_m=0.06), True)
              for k, it in enumerate(items)]
    return {k: torch.cat([s[k] for s in starts]) for k in starts[0]}


def test_initial_hands_face_the_object_and_clear_the_table(setup):
    hand, items, _, _ = setup
    x0 = _starts(hand, items, 16)
    rot = rot6d_to_matrix(x0["root_rot6d"])
    pos, lrot = hand.links(x0["root_pos_world"], rot, x0["q"])
    centers = hand.spheres_world(pos, lrot)
    assert ((centers[..., 2] - hand.sphere_radius) > 0).all()  # nothing below the table top
    palm_dir = torch.einsum("bij,j->bi", lrot[:, hand.palm_index], hand.palm_dir_palm)
    to_obj = torch.as_tensor(np.repeat(np.stack([it.mesh_world.centroid for it in items]), 16, 0),
                             dtype=torch.float32) - pos[:, hand.palm_index]
    cos = (palm_dir * torch.nn.functional.normalize(to_obj, dim=1)).sum(1)
    assert (cos > 0.3).float().mean() > 0.9


def test_optimiser_lowers_energy_and_keeps_limits(setup):
    hand, items, _, _ = setup
    n_per = 8
    energy = _energy(hand, items, n_per)
    x0 = _starts(hand, items, n_per)
    start = energy.terms(x0["root_pos_world"], x0["root_rot6d"], x0["q"], x0["contact_ids"])
    gen = torch.Generator().manual_seed(0)
    res = optimise(energy, x0["root_pos_world"], x0["root_rot6d"], x0["q"], x0["contact_ids"], FAST, gen, log_every=50)
    assert res.valid.all()
    assert res.terms["energy"].mean() < 0.5 * start["energy"].mean()
    assert res.terms["e_dis"].median() < start["e_dis"].median()
    assert res.terms["e_sdf"].median() < 0.01
    assert (res.q >= hand.lower - 1e-2).all() and (res.q <= hand.upper + 1e-2).all()
    # same seed, same result (bit for bit)
    gen = torch.Generator().manual_seed(0)
    again = optimise(energy, x0["root_pos_world"], x0["root_rot6d"], x0["q"], x0["contact_ids"], FAST, gen,
                     log_every=0)
    assert torch.equal(again.q, res.q) and torch.equal(again.root_pos_world, res.root_pos_world)


def test_non_finite_grasps_are_frozen_and_flagged(setup):
    hand, items, _, _ = setup
    energy = _energy(hand, items[:1], 4)
    x0 = _starts(hand, items[:1], 4)
    x0["q"][1] = float("nan")
    gen = torch.Generator().manual_seed(0)
    with pytest.raises(ValueError, match="NaN|non-finite|finite"):
        # the kernels refuse NaN input with a clear error naming the term
        optimise(energy, x0["root_pos_world"], x0["root_rot6d"], x0["q"], x0["contact_ids"],
                 AnnealingParams(steps=3), gen)


def test_seed_shard_writes_a_valid_table(setup, tmp_path):
    hand, items, work, hand_dir = setup
    cfg = {"scene": "table", "scales": [0.08], "poses_per_scale": 1, "grasps_per_item": 4, "steps": 80,
           "batch_size": 64, "max_dist_m": 1.0, "weights": {},
           "annealing": {"annealing_period": 2, "stepsize_period": 2},
           "init": {"distance_lower_m": 0.03, "distance_upper_m": 0.06}, "keep": {}, "metrics": {"simulate": False}}
    dirs = sorted((work / "assets" / "objects").iterdir())
    out = tmp_path / "shard.parquet"
    summary = run_seed_shard(hand_dir, dirs, cfg, 0, "cpu", out, work, evaluate=False)
    table = pq.read_table(out)
    assert table.num_rows == summary["kept"] == len(items) * 4
    assert not grasp_schema.validate_table(table, table.schema)
    assert grasp_schema.joint_names_of(table.schema) == {"inspire": hand.joint_names}
    q = np.stack(table.column("joint_pos_rad").to_numpy(zero_copy_only=False))
    assert q.shape == (table.num_rows, 6)
    quat = np.stack(table.column("root_quat_wxyz_world").to_numpy(zero_copy_only=False))
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-6) and (quat[:, 0] >= 0).all()
    # a rerun writes the same bytes
    out2 = tmp_path / "again.parquet"
    run_seed_shard(hand_dir, dirs, cfg, 0, "cpu", out2, work, evaluate=False)
    assert out.read_bytes() == out2.read_bytes()
    # a strict threshold keeps fewer
    strict = run_seed_shard(hand_dir, dirs, {**cfg, "keep": {"max_e_dis": 0.0}}, 0, "cpu", tmp_path / "s.parquet",
                            work, evaluate=False)
    assert strict["kept"] == 0


@pytest.mark.parametrize("name", ["inspire", "allegro"])
def test_no_self_penetration_at_the_reference_pose(hand_assets, name):
    from dexdata.hands import derived as hand_derived
    from dexdata.kernels.self_penetration import self_penetration

    hand = HandGeometry.load(hand_assets(name), "cpu")
    q = hand_derived.reference_configuration(hand.kin)
    pos, rot = hand.links(torch.zeros(1, 3), torch.eye(3)[None], q)
    centers = hand.spheres_world(pos, rot)
    assert self_penetration(centers, hand.sphere_radius, hand.sphere_pairs).item() == 0.0
    assert len(hand.sphere_pairs) > 0


@pytest.mark.parametrize("name", ["inspire", "allegro"])
def test_pruned_self_collision_pairs_lose_nothing_on_held_out_configurations(hand_assets, name, monkeypatch):
    import dexdata.grasp.hand as hand_module
    from dexdata.kernels.self_penetration import self_penetration

    pruned = HandGeometry.load(hand_assets(name), "cpu")
    monkeypatch.setattr(hand_module, "_drop_never_close", lambda pairs, *a, **k: pairs)
    full = HandGeometry.load(hand_assets(name), "cpu")
    assert len(pruned.sphere_pairs) < 0.5 * len(full.sphere_pairs)
    gen = torch.Generator().manual_seed(7)  # other configurations than the pruning's (seed 0)
    q = pruned.lower + torch.rand(4096, len(pruned.lower), generator=gen) * (pruned.upper - pruned.lower)
    pos, rot = pruned.links(torch.zeros(4096, 3), torch.eye(3).expand(4096, 3, 3), q)
    centers = pruned.spheres_world(pos, rot)
    e_pruned = self_penetration(centers, pruned.sphere_radius, pruned.sphere_pairs)
    e_full = self_penetration(centers, full.sphere_radius, full.sphere_pairs)
    assert float(e_full.max()) > 0.0  # some sampled configurations do self-collide
    torch.testing.assert_close(e_pruned, e_full)


def test_free_space_scene_has_no_table(setup, tmp_path):
    hand, _, work, hand_dir = setup
    dirs = sorted((work / "assets" / "objects").iterdir())
    items = shard_items(dirs, [0.08], "free", 1)
    assert [it.pose_id for it in items] == [-1] * len(dirs)
    assert all(np.allclose(it.object_pos_world, 0) for it in items)
    # the object is centred at the origin in free space, not resting on a table
    assert all(np.linalg.norm(it.mesh_world.vertices, axis=1).max() == pytest.approx(0.08, rel=1e-6) for it in items)
    cfg = {"scene": "free", "scales": [0.08], "poses_per_scale": 1, "grasps_per_item": 2, "steps": 20,
           "batch_size": 64, "max_dist_m": 1.0, "weights": {}, "annealing": {}, "init": {}, "keep": {},
           "metrics": {"simulate": False}}
    run_seed_shard(hand_dir, dirs, cfg, 0, "cpu", tmp_path / "free.parquet", work, evaluate=False)
    t = pq.read_table(tmp_path / "free.parquet").to_pandas()
    assert set(t["scene"]) == {"free"} and set(t["pose_id"]) == {-1}
