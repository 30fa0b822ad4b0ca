"""Articulation key poses: the posed scene matches SAPIEN, the optimiser lowers E_arti."""

from __future__ import annotations

import numpy as np
import pytest
import sapien
import torch

from dexdata.objects.articulated import write_articulated
from dexdata.grasp.articulation import handle_starts, keep_mask, load_articulated_scene, optimise_articulated
from dexdata.grasp.hand import HandGeometry
from dexdata.objects.items import table_mesh
from dexdata.kernels_setup import init_warp
from dexdata.physics import SimParams
from dexdata.physics.sapien.articulated import load_articulated
from dexdata.physics.sapien.scene import make_scene


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    root = tmp_path_factory.mktemp("arti")
    out = {}
    for family in ("drawer", "door_cabinet"):
        write_articulated(family, 4, root / family)
        out[family] = root / family
    return out


@pytest.mark.parametrize("family", ["drawer", "door_cabinet"])
def test_scene_links_are_where_sapien_puts_them(objects, family):
    scene = load_articulated_scene(objects[family])
    sim = make_scene(SimParams())
    art, _ = load_articulated(sim, objects[family])
    for link in art.links:
        if link.name not in scene.link_meshes_world:
            continue
        pose = link.entity_pose.to_transformation_matrix()
        import trimesh

        local = trimesh.load(objects[family] / f"meshes/{link.name}.obj", force="mesh", process=False)
        world = np.asarray(local.vertices) @ pose[:3, :3].T + pose[:3, 3]
        np.testing.assert_allclose(scene.link_meshes_world[link.name].vertices, world, atol=1e-5)
    assert scene.moving_mesh is scene.link_meshes_world[scene.interactable["link"]]
    assert abs(scene.merged_mesh().bounds[0, 2]) < 1e-3  # standing on the table


def test_starts_face_the_handle(hand_assets, objects):
    hand = HandGeometry.load(hand_assets("inspire"), "cpu")
    inter = load_articulated_scene(objects["drawer"]).interactable
    handle, pull = np.asarray(inter["handle_pos_obj_m"]), np.asarray(inter["handle_pull_dir_obj"])
    s = handle_starts(hand, handle, pull, 32, np.random.default_rng(0), (0.03, 0.06), np.pi / 6, 0.1, 0.1, 4)
    from dexdata.grasp.hand import rot6d_to_matrix

    rot = rot6d_to_matrix(s["root_rot6d"]).numpy()
    palm = s["root_pos_world"].numpy() + np.einsum("nij,j->ni", rot, hand.palm_center_root.numpy())
    facing = np.einsum("nij,j->ni", rot, hand.palm_dir_root.numpy())
    to_handle = handle - palm
    dist = np.linalg.norm(to_handle, axis=1)
    assert ((dist > 0.029) & (dist < 0.061)).all()
    assert (np.einsum("ni,ni->n", facing, to_handle / dist[:, None]) > 0.999).all()  # palm towards the handle
    assert (np.einsum("ni,i->n", -facing, pull) > np.cos(np.pi / 6) - 1e-6).all()  # from outside, within 30 deg


def test_optimiser_lowers_the_articulation_energy(hand_assets, objects):
    init_warp(None)
    hand = HandGeometry.load(hand_assets("inspire"), "cpu")
    scene = load_articulated_scene(objects["door_cabinet"])
    cfg = {"grasps_per_object": 12, "steps": 0, "annealing": {"stepsize_period": 3, "annealing_period": 2}}
    start = optimise_articulated(hand, scene, cfg, 0, table_mesh())
    done = optimise_articulated(hand, scene, {**cfg, "steps": 150}, 0, table_mesh())
    assert {"e_tws", "e_dis", "e_sdf"} <= set(done) and "e_fc" not in done
    assert done["energy"].mean() < 0.5 * start["energy"].mean()
    assert done["e_dis"].mean() < start["e_dis"].mean()
    assert (done["e_tws"] >= 0).all() and (done["e_tws"] <= 2).all()
    mask = keep_mask(done, {"max_e_sdf": 0.005, "max_e_dis": 0.04})
    assert mask.dtype == bool and mask.shape == (12,)
    with pytest.raises(ValueError, match="unknown term"):
        keep_mask(done, {"max_e_fc": 1.0})


def test_bad_folder_is_named(tmp_path):
    with pytest.raises((FileNotFoundError, ValueError), match=str(tmp_path / "nope")):
        load_articulated_scene(tmp_path / "nope")
