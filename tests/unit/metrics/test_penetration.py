"""Signed distances to hand geoms and the max penetration depth, on real hands and real trimesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dexdata.hands.folders import load_model_dir
from dexdata.hands.model import Geom, HandModel, Link
from dexdata.transforms import make_transform
from dexdata.metrics.penetration import HandGeometry, max_penetration_m

from test_sim_test import build_hand


def one_link_model(*geoms: Geom) -> HandModel:
    return HandModel(name="toy", source_path="toy", root_link="base",
                     links={"base": Link("base", geoms=tuple(geoms))}, joints=[], actuated=[])


def test_primitives_match_trimesh_signed_distance():
    rng = np.random.default_rng(0)
    rot = trimesh.transformations.rotation_matrix(0.4, [1, 1, 0])
    rot[:3, 3] = [0.01, -0.02, 0.03]
    geoms = {
        "box": Geom("box", rot, half_extents_m=(0.02, 0.01, 0.03)),
        "sphere": Geom("sphere", rot, radius_m=0.02),
        "capsule": Geom("capsule", rot, radius_m=0.01, length_m=0.04),
        "cylinder": Geom("cylinder", rot, radius_m=0.015, length_m=0.04),
    }
    from dexdata.hands.model import geom_mesh

    for kind, g in geoms.items():
        geo = HandGeometry(one_link_model(g))
        pts = rot[:3, 3] + rng.uniform(-0.04, 0.04, size=(150, 3))
        got = geo.signed_distances(np.eye(4)[None], pts, margin_m=1.0)[0]
        mesh = geom_mesh(g, sphere_subdivisions=4, sections=96)
        ref = trimesh.proximity.signed_distance(mesh, pts)  # positive inside
        assert np.abs(got - ref).max() < 1.5e-3, kind  # tessellation error only
        assert np.all(np.sign(got[np.abs(ref) > 2e-3]) == np.sign(ref[np.abs(ref) > 2e-3])), kind


def test_far_points_are_skipped_and_depth_is_exact_at_known_points():
    geo = HandGeometry(one_link_model(Geom("box", make_transform(), half_extents_m=(0.02, 0.01, 0.03))))
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.025], [0.5, 0.0, 0.0]])
    sd = geo.signed_distances(np.eye(4)[None], pts, margin_m=0.01)[0]
    assert sd[0] == pytest.approx(0.01)  # box centre: nearest face is y at 1 cm
    assert sd[1] == pytest.approx(0.005)
    assert sd[2] == -np.inf
    assert max_penetration_m(geo, np.eye(4)[None], pts) == pytest.approx(0.01)
    assert max_penetration_m(geo, np.eye(4)[None], pts[2:]) == 0.0


@pytest.fixture(scope="module")
def allegro(tmp_path_factory):
    _, model, _ = load_model_dir(build_hand(tmp_path_factory.mktemp("hand") / "model"))
    return HandGeometry(model)


def test_mesh_links_follow_the_fk_and_match_trimesh(allegro):
    rng = np.random.default_rng(1)
    q = np.full(allegro.kin.num_actuated, 0.3)
    root = trimesh.transformations.rotation_matrix(1.0, [0, 1, 1])
    root[:3, 3] = [0.2, 0.1, -0.3]
    poses = allegro.link_poses(q, root)
    li = allegro.link_names.index("link_7.0_tip")
    from dexdata.hands.model import link_collision_mesh

    mesh = link_collision_mesh(allegro.model, "link_7.0_tip").apply_transform(poses[li])
    pts = mesh.centroid + rng.uniform(-0.015, 0.015, size=(300, 3))
    got = allegro.signed_distances(poses, pts, margin_m=0.02)[li]
    ref = trimesh.proximity.signed_distance(mesh, pts)
    assert np.abs(got - ref).max() < 1e-6
    # the max over the whole hand is at least this link's depth
    assert max_penetration_m(allegro, poses, pts) >= max(0.0, ref.max()) - 1e-9


def test_points_inside_a_posed_palm_box(allegro):
    root = np.eye(4)
    root[:3, 3] = [1.0, 2.0, 3.0]
    poses = allegro.link_poses(np.zeros(allegro.kin.num_actuated), root)
    base = [s for s in allegro.shapes if allegro.link_names[s.link_index] == "base_link"][0]
    centre_world = (poses[base.link_index] @ base.origin_link)[:3, 3]
    depth = max_penetration_m(allegro, poses, centre_world[None])
    assert depth == pytest.approx(float(np.min(base.half_extents_m)), abs=1e-9)
    assert max_penetration_m(allegro, poses, centre_world[None] + 1.0) == 0.0


def test_wrong_joint_count(allegro):
    with pytest.raises(ValueError, match="expected 16"):
        allegro.link_poses(np.zeros(3), np.eye(4))
