"""The one URDF reader (dexdata.urdf): the same rules and the same error for hands and articulated objects."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dexdata.objects.articulated.reader import read_object_urdf
from dexdata.errors import DescriptionError, HandDescriptionError
from dexdata.hands.urdf import parse_urdf
from dexdata.urdf import read_urdf, resolve_mesh_path

_URDF = """<?xml version="1.0"?>
<robot name="two_links">
  <!-- a comment is ignored -->
  <link name="base">
    <collision><origin xyz="0 0 0.01" rpy="0 0 0"/><geometry><mesh filename="{mesh}"/></geometry></collision>
    <inertial><origin xyz="0 0 0.01" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-4" iyy="2e-4" izz="3e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="lid">
    <collision><geometry><box size="0.1 0.2 0.02"/></geometry></collision>
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="hinge" type="{jtype}">
    <parent link="base"/><child link="lid"/>
    <origin xyz="0 0 0.05" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 2 0"/>
    <limit lower="{lower}" upper="1.0" effort="1" velocity="1"/>
    <dynamics damping="0.3" friction="0.01"/>
  </joint>
</robot>
"""


def _package(tmp_path, mesh="package://pkg/meshes/base.obj", jtype="revolute", lower="0.0"):
    """<tmp>/pkg/meshes/base.obj and <tmp>/pkg/urdf/robot.urdf referring to it."""
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "urdf").mkdir()
    trimesh.creation.box((0.05, 0.05, 0.02)).export(tmp_path / "pkg" / "meshes" / "base.obj")
    urdf = tmp_path / "pkg" / "urdf" / "robot.urdf"
    urdf.write_text(_URDF.format(mesh=mesh, jtype=jtype, lower=lower))
    return urdf


def test_reader_reads_links_joints_and_geometry(tmp_path):
    tree = read_urdf(_package(tmp_path), read_visuals=True)
    assert tree.name == "two_links" and tree.root_link == "base" and list(tree.links) == ["base", "lid"]
    base, lid = tree.links["base"], tree.links["lid"]
    assert base.collisions[0].mesh_path == tmp_path / "pkg" / "meshes" / "base.obj"
    assert base.inertial.mass_kg == 0.2 and np.allclose(np.diag(base.inertial.inertia_kg_m2), [1e-4, 2e-4, 3e-4])
    assert lid.collisions[0].size_m == (0.1, 0.2, 0.02) and lid.visuals[0].radius_m == 0.01
    (hinge,) = tree.joints
    assert np.allclose(hinge.axis, [0, 1, 0]) and hinge.limit == (0.0, 1.0)
    assert hinge.damping == 0.3 and hinge.friction == 0.01
    assert np.allclose(hinge.origin_parent[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert read_urdf(_package(tmp_path / "b")).links["lid"].visuals == ()  # visuals only when asked


def test_hand_and_articulated_object_share_the_package_rule_and_the_joint_frames(tmp_path):
    urdf = _package(tmp_path)
    hand = parse_urdf(urdf)
    links, joints, root = read_object_urdf(urdf)
    assert hand.links["base"].geoms[0].mesh_path == str(resolve_mesh_path(urdf, "package://pkg/meshes/base.obj"))
    assert root == hand.root_link == "base" and list(links) == list(hand.links)
    (hj,), (aj,) = hand.joints, joints
    assert np.array_equal(hj.origin_parent, aj.origin_parent) and np.array_equal(hj.axis_child, aj.axis_joint)
    assert (hj.lower, hj.upper) == (aj.lower, aj.upper) == (0.0, 1.0)


@pytest.mark.parametrize("mesh, found", [
    ("package://pkg/meshes/base.obj", True),  # <folder>/pkg/rel, searched upwards
    ("package://meshes/base.obj", True),  # <folder>/pkg/rel one folder up (pkg = meshes, rel = base.obj)
    ("../meshes/base.obj", True),  # relative to the URDF folder
    ("package://other/meshes/nothere.obj", False),
])
def test_one_package_rule(tmp_path, mesh, found):
    urdf = _package(tmp_path, mesh=mesh)
    if found:
        assert resolve_mesh_path(urdf, mesh).resolve() == (tmp_path / "pkg" / "meshes" / "base.obj").resolve()
        return
    for read in (read_urdf, parse_urdf):
        with pytest.raises(DescriptionError, match=r"robot\.urdf: description: link 'base' collision #0: mesh file "
                                                   r"'package://other/meshes/nothere\.obj' not found"):
            read(urdf)


def test_consumers_keep_their_joint_rules(tmp_path):
    """Continuous: a hand's revolute [-pi, pi], an articulated object's unlimited continuous joint."""
    urdf = _package(tmp_path, jtype="continuous")
    (hj,) = parse_urdf(urdf).joints
    assert hj.kind == "revolute" and (hj.lower, hj.upper) == (-np.pi, np.pi)
    (aj,) = read_object_urdf(urdf)[1]
    assert aj.type == "continuous" and aj.lower is None and aj.upper is None
    inverted = _package(tmp_path / "inv", lower="2.0")
    with pytest.raises(HandDescriptionError, match="limit lower 2.0 > upper 1.0"):
        parse_urdf(inverted)
    assert read_object_urdf(inverted)[1][0].lower == 2.0  # an empty range: the ingest rejects it, naming the joint


@pytest.mark.parametrize("edit, reason", [
    (("<child link=\"lid\"/>", "<child link=\"ghost\"/>"), "joint 'hinge': child link 'ghost' does not exist"),
    (("<axis xyz=\"0 2 0\"/>", "<axis xyz=\"0 0 0\"/>"), "joint 'hinge': zero axis"),
    (("xyz=\"0 0 0.05\"", "xyz=\"0 nan 0.05\""), "joint 'hinge' origin xyz: non-finite value"),
    (("type=\"revolute\"", "type=\"ball\""), "joint 'hinge': unsupported joint type 'ball'"),
    (("</robot>", "<joint name=\"loop\" type=\"fixed\"><parent link=\"lid\"/><child link=\"base\"/></joint></robot>"),
     "no root link: joints 'hinge' -> 'loop' form a loop (through link 'base')"),
    (("<link name=\"lid\">", "<link name=\"base\">"), "link 'base' is defined twice"),
    (("</robot>", "<robot>"), "XML syntax error"),
])
def test_both_consumers_raise_the_same_error(tmp_path, edit, reason):
    urdf = _package(tmp_path)
    urdf.write_text(urdf.read_text().replace(*edit))
    for read in (read_urdf, parse_urdf, read_object_urdf):
        with pytest.raises(DescriptionError) as info:
            read(urdf)
        assert str(urdf) in str(info.value) and reason in str(info.value)
        assert isinstance(info.value, ValueError)
