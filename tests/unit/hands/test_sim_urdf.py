"""Sim URDF export, checked against SAPIEN 3 (physx CPU, no renderer) and the original URDFs."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from lxml import etree
from scipy.spatial.transform import Rotation

from dexdata.hands.kinematics import HandKinematics, floating_root_values
from dexdata.hands.model import geom_mesh, link_collision_mesh
from dexdata.hands.registry import HandSpec, builtin_hand_entries, load_hand, resolve_description
from dexdata.hands.sim_urdf import FLOATING_BASE_LINK, FLOATING_JOINT_NAMES, write_sim_urdf

HANDS = ["inspire", "ability", "allegro", "shadow", "leap"]
N_CONFIGS = 1000
TOL_M = 1e-5


def hand(name: str, **overrides):
    return load_hand(HandSpec.from_config(name, dict(builtin_hand_entries()[name], **overrides)))


def sapien_articulation(urdf: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import sapien
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    art = loader.load(str(urdf))
    return scene, art  # keep the scene alive with the articulation


def compare_with_sapien(art, kin: HandKinematics, q_full: np.ndarray, pos: np.ndarray, rot: np.ndarray, extra=None):
    """Set SAPIEN qpos from our joint values (by name); return max position / rotation error.

    ``q_full`` (N, J) in kin.joint_names order; ``extra`` maps other SAPIEN joint names to (N,).
    ``pos`` (N, L, 3), ``rot`` (N, L, 3, 3) are the expected link poses in SAPIEN's world.
    """
    col = {n: i for i, n in enumerate(kin.joint_names)}
    names = [j.name for j in art.get_active_joints()]
    links = {l.name: l for l in art.get_links()}
    assert set(kin.link_names) <= set(links)
    cols = np.stack([extra[n] if extra and n in extra else q_full[:, col[n]] for n in names], axis=1)
    perr = rerr = 0.0
    for b in range(cols.shape[0]):
        art.set_qpos(cols[b].astype(np.float32))
        for i, ln in enumerate(kin.link_names):
            pose = links[ln].entity_pose
            perr = max(perr, float(np.abs(pose.p - pos[b, i]).max()))
            r = Rotation.from_quat(np.asarray(pose.q)[[1, 2, 3, 0]]).as_matrix()
            rerr = max(rerr, float(np.abs(r - rot[b, i]).max()))
    return perr, rerr


@pytest.mark.parametrize("name", HANDS)
def test_fk_matches_sapien_fixed(tmp_path, name):
    model = hand(name)
    kin = HandKinematics(model, dtype=torch.float64)
    urdf = write_sim_urdf(model, tmp_path / f"{name}.urdf", floating=False)
    text = urdf.read_text()
    assert "<mimic" not in text and "<visual" not in text
    _scene, art = sapien_articulation(urdf)
    assert art.dof == len(kin.joint_names) - len(model.locked)
    q = kin.sample_actuated(N_CONFIGS, torch.Generator().manual_seed(0))
    pos, rot = kin.forward(q)
    perr, rerr = compare_with_sapien(art, kin, kin.full_joint_values(q).numpy(), pos.numpy(), rot.numpy())
    assert perr <= TOL_M and rerr <= 1e-5, (perr, rerr)


@pytest.mark.parametrize("name", HANDS)
def test_fk_matches_sapien_floating(tmp_path, name):
    model = hand(name)
    kin = HandKinematics(model, dtype=torch.float64)
    urdf = write_sim_urdf(model, tmp_path / f"{name}_floating.urdf", floating=True)
    _scene, art = sapien_articulation(urdf)
    assert art.dof == len(kin.joint_names) + 6
    assert {j.name for j in art.get_active_joints()} >= set(FLOATING_JOINT_NAMES)
    q = kin.sample_actuated(N_CONFIGS, torch.Generator().manual_seed(1))
    root_rot = torch.as_tensor(Rotation.random(N_CONFIGS, random_state=1).as_matrix())
    root_pos = (torch.rand(N_CONFIGS, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1)) - 0.5) * 2.0
    values = floating_root_values(root_pos, root_rot).numpy()
    pos, rot = kin.forward(q, root_pos, root_rot)
    extra = {n: values[:, i] for i, n in enumerate(FLOATING_JOINT_NAMES)}
    perr, rerr = compare_with_sapien(art, kin, kin.full_joint_values(q).numpy(), pos.numpy(), rot.numpy(), extra)
    assert perr <= TOL_M and rerr <= 1e-5, (perr, rerr)


def original_without_mimic(src: Path, dst: Path) -> Path:
    """Copy of an original URDF with <visual> and <mimic> removed and mesh paths made absolute."""
    tree = etree.parse(str(src))
    for tag in ("visual", "mimic"):
        for el in list(tree.getroot().iter(tag)):
            el.getparent().remove(el)
    for mesh in tree.getroot().iter("mesh"):
        mesh.set("filename", os.path.join(str(src.parent), mesh.get("filename")))
    tree.write(str(dst))
    return dst


@pytest.mark.parametrize("name", ["inspire", "ability", "allegro"])
def test_fk_matches_original_urdf_in_sapien(tmp_path, name):
    spec = HandSpec.from_config(name, builtin_hand_entries()[name])
    model = load_hand(spec)
    kin = HandKinematics(model, dtype=torch.float64)
    _scene, art = sapien_articulation(original_without_mimic(resolve_description(spec.description), tmp_path / "o.urdf"))
    links = {l.name: l for l in art.get_links()}
    col = {n: i for i, n in enumerate(kin.joint_names)}
    names = [j.name for j in art.get_active_joints()]
    q = kin.sample_actuated(200, torch.Generator().manual_seed(2))
    full = kin.full_joint_values(q).numpy()
    pos, _ = kin.forward(q)
    err = 0.0
    for b in range(q.shape[0]):
        # joints above the hand root (inspire's wrist) stay at 0
        art.set_qpos(np.array([full[b, col[n]] if n in col else 0.0 for n in names], dtype=np.float32))
        root = links[model.root_link].entity_pose.inv()
        for i, ln in enumerate(kin.link_names):
            err = max(err, float(np.abs((root * links[ln].entity_pose).p - pos[b, i].numpy()).max()))
    assert err <= TOL_M, err


@pytest.mark.parametrize("name", HANDS)
def test_collision_shapes_land_where_the_model_says(tmp_path, name):
    """Each SAPIEN collision shape has the model's size and pose in the link frame."""
    model = hand(name)
    _scene, art = sapien_articulation(write_sim_urdf(model, tmp_path / "h.urdf", floating=False))
    for link in art.get_links():
        if link.name not in model.links:
            continue
        geoms = model.links[link.name].geoms
        shapes = link.get_collision_shapes()
        assert len(shapes) == len(geoms), link.name
        for shape, geom in zip(shapes, geoms):
            pose = shape.local_pose.to_transformation_matrix()
            kind = type(shape).__name__
            if geom.kind == "box":
                assert kind == "PhysxCollisionShapeBox"
                np.testing.assert_allclose(shape.half_size, geom.half_extents_m, atol=1e-7)
                np.testing.assert_allclose(pose, geom.origin_link, atol=1e-6)
            elif geom.kind == "sphere":
                assert kind == "PhysxCollisionShapeSphere"
                assert shape.radius == pytest.approx(geom.radius_m, abs=1e-7)
                np.testing.assert_allclose(pose[:3, 3], geom.origin_link[:3, 3], atol=1e-6)
            elif geom.kind in ("capsule", "cylinder"):
                assert shape.radius == pytest.approx(geom.radius_m, abs=1e-7)
                assert shape.half_length == pytest.approx(geom.length_m / 2, abs=1e-7)
                np.testing.assert_allclose(pose[:3, 3], geom.origin_link[:3, 3], atol=1e-6)
                # PhysX shapes run along their x axis; it must be the model's z axis (either sign)
                assert abs(pose[:3, 0] @ geom.origin_link[:3, 2]) == pytest.approx(1.0, abs=1e-6)
            else:
                assert kind == "PhysxCollisionShapeConvexMesh"
                verts = np.asarray(shape.vertices) * np.asarray(shape.scale)
                world = verts @ pose[:3, :3].T + pose[:3, 3]
                ours = geom_mesh(geom).vertices
                # PhysX cooking keeps a subset of the points (<= 255 hull vertices): the cooked hull
                # lies inside our AABB and spans it up to a fraction of a millimetre
                assert np.all(world.min(0) >= ours.min(0) - 1e-6) and np.all(world.max(0) <= ours.max(0) + 1e-6)
                np.testing.assert_allclose(world.min(0), ours.min(0), atol=1e-3)
                np.testing.assert_allclose(world.max(0), ours.max(0), atol=1e-3)


def test_floating_structure_and_mesh_dir(tmp_path):
    model = hand("inspire")
    urdf = write_sim_urdf(model, tmp_path / "f.urdf", floating=True, mesh_dir=tmp_path / "meshes")
    root = etree.parse(str(urdf)).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    kinds = [joints[n].get("type") for n in FLOATING_JOINT_NAMES]
    assert kinds == ["prismatic"] * 3 + ["revolute"] * 3
    assert joints[FLOATING_JOINT_NAMES[0]].find("parent").get("link") == FLOATING_BASE_LINK
    assert joints[FLOATING_JOINT_NAMES[-1]].find("child").get("link") == model.root_link
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(Path(m).parent == (tmp_path / "meshes").resolve() and Path(m).is_file() for m in meshes)
    for inertial in root.iter("inertial"):
        assert float(inertial.find("mass").get("value")) > 0


def test_locked_joints_become_fixed(tmp_path):
    model = hand("shadow", root_link="rh_forearm", locked={"rh_WRJ1": 0.3, "rh_WRJ2": -0.2})
    kin = HandKinematics(model, dtype=torch.float64)
    urdf = write_sim_urdf(model, tmp_path / "s.urdf", floating=False)
    _scene, art = sapien_articulation(urdf)
    assert art.dof == 22 and "rh_WRJ1" not in {j.name for j in art.get_active_joints()}
    q = kin.sample_actuated(50, torch.Generator().manual_seed(3))
    pos, rot = kin.forward(q)
    perr, _ = compare_with_sapien(art, kin, kin.full_joint_values(q).numpy(), pos.numpy(), rot.numpy())
    assert perr <= TOL_M


def test_link_collision_mesh_all_hands():
    for name in HANDS:
        model = hand(name)
        for link in model.links.values():
            mesh = link_collision_mesh(model, link.name)
            assert (len(mesh.vertices) > 0) == bool(link.geoms), (name, link.name)
            assert np.all(np.isfinite(mesh.vertices))
