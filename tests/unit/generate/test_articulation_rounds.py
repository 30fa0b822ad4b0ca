"""Articulation rounds: the part-labelled cloud, the handle-region debias, and one round's steps on a
real procedural drawer and the inspire hand (train, propose with E_tws, merge; the empty round)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
import trimesh

from dexdata.config import DEFAULT_CONFIG_PATH, check_config, load_yaml
from dexdata.debias.articulated import ArticulationDebiasParams, articulation_conditions, handle_candidates
from dexdata.errors import ConfigError
from dexdata.generate import articulation as arti
from dexdata.grasp.articulation import (
    articulated_cloud, articulated_energy, handle_starts, load_articulated_scene, task_condition,
)
from dexdata.grasp.energy import EnergyWeights
from dexdata.model.data import quat_wxyz_to_matrix
from dexdata.objects.items import table_mesh
from dexdata.grasp.hand import HandGeometry, matrix_to_quat_wxyz, rot6d_to_matrix
from dexdata.objects import articulated as art
from dexdata.seed.schema import articulation_schema


@pytest.fixture(scope="module")
def drawer(tmp_path_factory):
    d = tmp_path_factory.mktemp("arti") / "art-drawer-0000"
    art.write_articulated("drawer", 3, d)
    return d


def _distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    return np.abs(trimesh.proximity.signed_distance(mesh, points))


def test_cloud_tells_the_moving_part_apart(drawer):
    scene = load_articulated_scene(drawer)
    cloud = articulated_cloud(scene, 128, seed=0)
    assert cloud.points_obj_m.shape == (128, 3) and cloud.on_part.sum() == 64
    assert (cloud.on_part[0::2]).all() and not cloud.on_part[1::2].any()
    part, base = cloud.points_obj_m[cloud.on_part], cloud.points_obj_m[~cloud.on_part]
    assert _distance(scene.moving_mesh, part).max() < 1e-4
    static = trimesh.util.concatenate(scene.static_meshes())
    assert _distance(static, base).max() < 1e-4
    assert cloud.features().shape == (128, 4) and (cloud.features()[:, 3] == cloud.on_part).all()
    again = articulated_cloud(scene, 128, seed=0)
    assert np.array_equal(again.points_obj_m, cloud.points_obj_m)
    task = task_condition(scene.interactable)
    assert task[:2].tolist() == [0.0, 1.0] and np.isclose(np.linalg.norm(task[2:]), 1.0)  # prismatic
    with pytest.raises(ValueError, match="even"):
        articulated_cloud(scene, 7, seed=0)


def test_conditions_are_handle_points_inverse_to_their_counts(drawer):
    scene = load_articulated_scene(drawer)
    cloud = articulated_cloud(scene, 256, seed=0)
    clouds = {"a": cloud, "b": cloud}
    inter = {"a": scene.interactable, "b": scene.interactable}
    params = ArticulationDebiasParams(handle_radius_m=0.05)
    cand = handle_candidates(cloud, scene.interactable["handle_pos_obj_m"], 0.05)
    assert cand.any() and (cloud.on_part[cand]).all()
    hot = int(np.flatnonzero(cand)[0])
    stored = {"a": np.full(40, hot)}  # object a: 40 successes, all at one point; b: none
    rows = articulation_conditions(stored, clouds, inter, 200, np.random.default_rng(0), params)
    assert len(rows) == 200 and [r["proposal_id"] for r in rows] == list(range(200))
    per = {o: sum(r["object_id"] == o for r in rows) for o in ("a", "b")}
    assert per["b"] > 5 * per["a"]  # fewest successes, most proposals
    assert all(cand[r["point_index"]] for r in rows)  # on the moving part, near the handle
    a_points = [r["point_index"] for r in rows if r["object_id"] == "a"]
    assert hot not in a_points or a_points.count(hot) < len(a_points) / cand.sum() + 1
    again = articulation_conditions(stored, clouds, inter, 200, np.random.default_rng(0), params)
    assert again == rows


def _keys_table(hand: HandGeometry, scene, n: int) -> pa.Table:
    """Key poses facing the drawer's handle (the seed's starts, not optimised) as a round's keys table."""
    inter = scene.interactable
    s = handle_starts(hand, np.asarray(inter["handle_pos_obj_m"]), np.asarray(inter["handle_pull_dir_obj"]), n,
                      np.random.default_rng(0), (0.0, 0.01), 0.2, 0.3, 0.05, 4)
    rot = rot6d_to_matrix(s["root_rot6d"]).numpy()
    rows = [{"object_id": scene.object_id, "family": "drawer", "hand": hand.name, "grasp_id": i,
             "joint_type": inter["type"], "joint_value": 0.0,
             "root_pos_world_m": s["root_pos_world"][i].tolist(),
             "root_quat_wxyz_world": matrix_to_quat_wxyz(rot[i][None].astype(float))[0].tolist(),
             "joint_pos_rad": s["q"][i].tolist(), "contact_ids": s["contact_ids"][i].tolist(),
             "e_tws": 0.1, "e_dis": 0.0, "e_sdf": 0.0, "e_self": 0.0, "e_joint": 0.0, "energy": 0.1,
             "round": 0, "source": "seed", "point_index": 0} for i in range(n)]
    return pa.Table.from_pylist(rows, schema=arti.keys_schema(hand.name, hand.joint_names))


MODEL = {"pointnet_layers": [3, 16, 32, 64, 32], "cvae_layers": [32, 32], "latent_dim": 8, "global_points": 64}
TRAIN = {"steps": 20, "batch_size": 8, "lr": 1e-3}


def test_empty_round_writes_an_untrained_checkpoint_and_proposes_nothing(hand_assets, drawer, tmp_path):
    hand_dir = hand_assets("inspire")
    hand = HandGeometry.load(hand_dir)
    empty = tmp_path / "keys.parquet"
    pq.write_table(arti.keys_schema(hand.name, hand.joint_names).empty_table(), empty)
    ckpt = tmp_path / "m.pt"
    arti.train_round(hand_dir, empty, [drawer], MODEL, TRAIN, 128, 0, 1, "cpu", ckpt, tmp_path / "c.csv",
                     tmp_path / "c.png")
    assert torch.load(ckpt, weights_only=False)["trained"] is False
    gen = {"articulation": {"max_proposals": 8, "num_points": 128}, "scaling_ratio": 10,
           "post_opt": {"steps": 5, "batch_size": 64}}
    s = arti.propose_round(hand_dir, ckpt, empty, [drawer], {}, gen, 0, 1, "cpu", tmp_path / "p.parquet")
    assert s["proposals"] == 0 and pq.read_table(tmp_path / "p.parquet").num_rows == 0


def test_a_round_proposes_on_the_moving_part_and_merges(hand_assets, drawer, tmp_path):
    """Train on key poses at the handle, propose conditioned on the drawer's handle region: the
    post-optimised proposals' contacts lie on the drawer (the moving part), not the carcass; the
    merge adds the simulator's successes (here: labels written for every planned proposal)."""
    hand_dir = hand_assets("inspire")
    hand = HandGeometry.load(hand_dir)
    scene = load_articulated_scene(drawer)
    keys = _keys_table(hand, scene, 8)
    cloud = articulated_cloud(scene, 128, 0)
    from dexdata.debias.associate import HandHeading
    from dexdata.debias.articulated import associate_articulated
    points = associate_articulated(keys, {scene.object_id: cloud}, HandHeading.load(hand_dir))
    assert cloud.on_part[points].all()  # associated points are on the moving part
    keys = keys.set_column(keys.schema.get_field_index("point_index"), keys.schema.field("point_index"),
                           pa.array(points.astype(np.int32), pa.int32()))
    keys_path = tmp_path / "r0-keys.parquet"
    pq.write_table(keys, keys_path)
    ckpt = tmp_path / "m.pt"
    arti.train_round(hand_dir, keys_path, [drawer], MODEL, TRAIN, 128, 0, 1, "cpu", ckpt, tmp_path / "c.csv",
                     tmp_path / "c.png")
    state = torch.load(ckpt, weights_only=False)
    assert state["trained"] and state["spec"]["pointnet_layers"][0] == 4 and "task" in state["spec"]["conditions"]
    gen = {"articulation": {"max_proposals": 6, "num_points": 128, "handle_radius_m": 0.05}, "scaling_ratio": 1,
           "post_opt": {"steps": 30, "batch_size": 64, "weights": {"dis": 100.0, "sdf": 100.0, "self": 10.0,
                                                                    "joint": 1.0}}}
    keep = {"max_e_dis": 1.0}
    out = tmp_path / "proposals.parquet"
    s = arti.propose_round(hand_dir, ckpt, keys_path, [drawer], {"keep": keep}, gen, 0, 1, "cpu", out)
    props = pq.read_table(out)
    assert s["proposals"] == 6 and props.num_rows >= 1
    assert set(props.column("grasp_id").to_pylist()) <= set(range(1_000_000, 1_000_006))
    rows = props.to_pylist()
    static = trimesh.util.concatenate(scene.static_meshes())
    pos = torch.tensor([r["root_pos_world_m"] for r in rows], dtype=torch.float32)
    quat = np.array([r["root_quat_wxyz_world"] for r in rows])
    rot = torch.tensor(quat_wxyz_to_matrix(quat), dtype=torch.float32)
    q = torch.tensor([r["joint_pos_rad"] for r in rows], dtype=torch.float32)
    link_pos, link_rot = hand.links(pos, rot, q)
    contacts, _ = hand.contacts_world(link_pos, link_rot, torch.tensor([r["contact_ids"] for r in rows]))
    c = contacts.reshape(-1, 3).numpy().astype(float)
    assert np.median(_distance(scene.moving_mesh, c)) < np.median(_distance(static, c))
    assert all(cloud.on_part[r["point_index"]] for r in rows)  # conditioned on the handle region


def test_budget_rule_raises_a_hand_with_few_successes_to_the_floor():
    """pi x |round r-1|, raised to min_proposals, capped at max_proposals; nothing for an empty round."""
    assert arti.num_proposals(1, 10, 32, 32) == 32  # shadow's one seed success: 10 -> the floor
    assert arti.num_proposals(3, 10, 32, 32) == 32  # inspire's round 1: 30 -> the floor
    assert arti.num_proposals(14, 10, 32, 32) == 32  # ability: the cap, as before
    assert arti.num_proposals(3, 10, 64, 16) == 30  # above the floor: pi x |round r-1|
    assert arti.num_proposals(1, 10, None, 16) == 16 and arti.num_proposals(5, 10, None, 16) == 50  # no cap
    assert arti.num_proposals(1, 10, 8, 32) == 8  # the cap wins over a default floor
    assert arti.num_proposals(0, 10, 32, 32) == 0  # empty round r-1: untrained checkpoint, no proposals
    assert arti.num_proposals(1, 10, 32) == 10  # no floor: the rule before issue #17's budget
    with pytest.raises(ConfigError, match="min_proposals"):
        arti.num_proposals(1, 10, 32, -1)


def test_config_check_refuses_a_floor_above_the_cap():
    cfg = load_yaml(DEFAULT_CONFIG_PATH)
    cfg["generate"]["articulation"].update(min_proposals=40, max_proposals=32)
    with pytest.raises(ConfigError, match="min_proposals: 40 exceeds generate.articulation.max_proposals"):
        check_config(cfg)
    cfg = load_yaml(DEFAULT_CONFIG_PATH)
    del cfg["generate"]["articulation"]["min_proposals"]
    cfg["generate"]["articulation"]["max_proposals"] = 8  # lowering only the cap is fine: the cap wins
    assert check_config(cfg)["generate"]["articulation"]["min_proposals"] == 32


def test_post_opt_projects_joints_onto_the_limits_and_measures_the_projected_pose(hand_assets, drawer):
    """Poses whose joints lie past the limits (as the annealing leaves Shadow's: e_joint 0.02-0.12
    against articulation.keep's 0.001) come back inside the limits, with every term measured at
    the returned pose, so articulation.keep judges the pose the planner gets."""
    hand_dir = hand_assets("inspire")
    hand = HandGeometry.load(hand_dir)
    scene = load_articulated_scene(drawer)
    keys = _keys_table(hand, scene, 4)
    m = quat_wxyz_to_matrix(np.asarray(keys.column("root_quat_wxyz_world").to_pylist(), float))
    q = np.asarray(keys.column("joint_pos_rad").to_pylist(), float)
    q[:, 0] = hand.upper[0].item() + 0.3  # past the limit by 0.3 rad
    sampled = {"root_pos": np.asarray(keys.column("root_pos_world_m").to_pylist(), float),
               "root_rot6d": np.concatenate([m[:, :, 0], m[:, :, 1]], 1), "q": q}
    post = {"steps": 2, "weights": {"dis": 100.0, "sdf": 100.0, "self": 10.0, "joint": 1.0}}
    res = arti.post_optimise(hand, scene, sampled, np.arange(4), {}, post, 0, "test")
    lo, hi = hand.lower.numpy(), hand.upper.numpy()
    assert res["projected"].all()
    assert ((res["q"] >= lo - 1e-7) & (res["q"] <= hi + 1e-7)).all()
    assert np.all(res["e_joint"] == 0.0)
    # the terms are those of the returned pose
    energy = articulated_energy(hand, scene, 4, EnergyWeights.from_config({**post["weights"], "fc": 1.0}), {}, 0,
                                table_mesh())
    f32 = dict(dtype=torch.float32)
    r = torch.as_tensor(res["root_rot"], **f32)
    again = energy.terms(torch.as_tensor(res["root_pos"], **f32), torch.cat([r[:, :, 0], r[:, :, 1]], 1),
                         torch.as_tensor(res["q"], **f32), torch.as_tensor(res["contacts"]))
    for term in ("e_tws", "e_dis", "e_sdf", "e_self", "e_joint"):
        assert np.allclose(again[term].detach().numpy(), res[term], atol=1e-5), term
    assert arti.keep_mask(res, {"max_e_joint": 0.0}).all()
    assert arti.rejections(res, {"max_e_joint": 0.0, "max_e_dis": -1.0}) == {"non_finite": 0, "max_e_joint": 0,
                                                                            "max_e_dis": 4}


def test_a_round_with_one_success_proposes_the_floor(hand_assets, drawer, tmp_path):
    """Shadow's case in the default run: round 0 holds one demonstration. pi x 1 = 1 proposal here
    (scaling_ratio 1) before the budget rule; the floor gives min_proposals, and the summary says
    why the others were not kept."""
    hand_dir = hand_assets("inspire")
    hand = HandGeometry.load(hand_dir)
    scene = load_articulated_scene(drawer)
    keys = _keys_table(hand, scene, 1)
    keys_path = tmp_path / "r0-keys.parquet"
    pq.write_table(keys, keys_path)
    ckpt = tmp_path / "m.pt"
    arti.train_round(hand_dir, keys_path, [drawer], MODEL, {**TRAIN, "steps": 5}, 128, 0, 1, "cpu", ckpt,
                     tmp_path / "c.csv", tmp_path / "c.png")
    gen = {"articulation": {"max_proposals": 8, "min_proposals": 6, "num_points": 128}, "scaling_ratio": 1,
           "post_opt": {"steps": 10, "batch_size": 64, "weights": {"dis": 100.0, "sdf": 100.0, "self": 10.0,
                                                                    "joint": 1.0}}}
    keep = {"max_e_dis": 1.0, "max_e_joint": 0.0}
    out = tmp_path / "proposals.parquet"
    s = arti.propose_round(hand_dir, ckpt, keys_path, [drawer], {"keep": keep}, gen, 0, 1, "cpu", out)
    props = pq.read_table(out)
    assert s["proposals"] == 6 and s["proposals_per_object"] == {scene.object_id: 6}
    assert s["kept"] == props.num_rows and s["kept"] + max(s["rejected_by"].values()) >= 6
    assert s["rejected_by"]["max_e_joint"] == 0  # projected onto the limits: never dropped for e_joint
    q = np.asarray(props.column("joint_pos_rad").to_pylist(), float).reshape(props.num_rows, -1)
    assert ((q >= hand.lower.numpy() - 1e-6) & (q <= hand.upper.numpy() + 1e-6)).all()


def test_handle_frame_puts_the_handle_at_the_origin_and_the_pull_along_z(drawer, tmp_path):
    """The frame DexSimple's articulation poses live in: a pose's place relative to the handle is
    what transfers from one object to another (Shadow's one faucet success proposed the faucet's
    absolute pose inside the drawer and the door cabinet: never_touched)."""
    scene = load_articulated_scene(drawer)
    inter = scene.interactable
    origin, rot = arti.handle_frame(inter)
    assert np.allclose(origin, inter["handle_pos_obj_m"])
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(rot), 1.0)
    pull = np.asarray(inter["handle_pull_dir_obj"], float)
    assert np.allclose(rot[:, 2], pull / np.linalg.norm(pull))
    up = arti.handle_frame({"handle_pos_obj_m": [0, 0, 0.1], "handle_pull_dir_obj": [0.0, 0.0, 1.0]})[1]
    assert np.allclose(up, np.eye(3))  # a vertical pull: x stays the world x
    cloud = articulated_cloud(scene, 128, 0)
    local = arti.cloud_in_frame(cloud, origin, rot)
    assert np.allclose(local.points_obj_m @ rot.T + origin, cloud.points_obj_m)
    assert np.array_equal(local.on_part, cloud.on_part)
    # a key pose 5 cm out along the pull, in the handle frame, whatever the object
    keys = pa.Table.from_pylist([{"object_id": scene.object_id,
                                  "root_pos_world_m": (origin + 0.05 * rot[:, 2]).tolist(),
                                  "root_quat_wxyz_world": matrix_to_quat_wxyz(rot[None])[0].tolist()}])
    local_keys = arti.keys_in_frame(keys, {scene.object_id: (origin, rot)})
    assert np.allclose(local_keys.column("root_pos_world_m").to_pylist()[0], [0.0, 0.0, 0.05])
    assert np.allclose(np.abs(local_keys.column("root_quat_wxyz_world").to_pylist()[0]), [1.0, 0.0, 0.0, 0.0])


def test_propose_refuses_an_object_frame_checkpoint(hand_assets, drawer, tmp_path):
    hand_dir = hand_assets("inspire")
    hand = HandGeometry.load(hand_dir)
    keys_path = tmp_path / "r0-keys.parquet"
    pq.write_table(_keys_table(hand, load_articulated_scene(drawer), 2), keys_path)
    ckpt = tmp_path / "m.pt"
    arti.train_round(hand_dir, keys_path, [drawer], MODEL, {**TRAIN, "steps": 2}, 128, 0, 1, "cpu", ckpt,
                     tmp_path / "c.csv", tmp_path / "c.png")
    state = torch.load(ckpt, weights_only=False)
    assert state["provenance"]["frame"] == "handle"
    del state["provenance"]["frame"]  # what a checkpoint of the object-frame code holds
    torch.save(state, ckpt)
    gen = {"articulation": {"max_proposals": 4, "num_points": 128}, "scaling_ratio": 1, "post_opt": {"steps": 2}}
    with pytest.raises(ValueError, match="object frame.*retrain"):
        arti.propose_round(hand_dir, ckpt, keys_path, [drawer], {}, gen, 0, 1, "cpu", tmp_path / "p.parquet")
