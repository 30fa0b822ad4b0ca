"""Articulated objects: procedural families and PartNet-Mobility ingest, checked in real SAPIEN physics."""

import filecmp
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dexdata.objects import articulated as art
from dexdata.objects.articulated import writer as art_writer
from dexdata.errors import DescriptionError
from dexdata.physics import SimParams
from dexdata.physics.sapien.articulated import load_articulated
from dexdata.physics.sapien.scene import make_scene

# (family, seed) covering every variant: lid tab/edge, knob/bar handles, side doors hinged on
# either edge (opening sign -1 and +1), the oven door, lift and swing faucet levers
SIM_CASES = [
    ("laptop", 0), ("laptop", 1), ("lid_box", 0), ("lid_box", 2), ("drawer", 0), ("drawer", 1),
    ("door_cabinet", 0), ("door_cabinet", 2), ("door_cabinet", 10), ("faucet", 0), ("faucet", 3),
]
FAST_COACD = art.CoacdParams(threshold=0.1, max_convex_hull=4, preprocess_resolution=20, resolution=300,
                             mcts_iterations=10, mcts_nodes=5, mcts_max_depth=1)


def _step(scene, seconds=1.0):
    for _ in range(int(round(seconds / SimParams().timestep_s))):
        scene.step()


def _drive_open(folder: Path):
    """Load the object, PD-drive the interactable joint to its open target for 1 s.

    Returns (metadata, how far it opened (rad or m, positive = towards open), root displacement (m),
    passive drift of the closed joint over the 1 s before the drive).
    """
    meta = art.read_articulation(folder)
    inter = meta["interactable"]
    scene = make_scene(SimParams())
    arti, joint = load_articulated(scene, folder)
    index = [j.name for j in arti.get_active_joints()].index(inter["joint"])
    root_p0 = np.array(arti.links[0].entity_pose.p)
    _step(scene, 1.0)  # passive: the joint must stay closed
    drift = abs(float(arti.get_qpos()[index]) - inter["closed"])
    joint.set_drive_properties(2000.0, 200.0, mode="acceleration")
    joint.set_drive_target(inter["open_target"])
    _step(scene, 1.0)
    moved_root = float(np.linalg.norm(np.array(arti.links[0].entity_pose.p) - root_p0))
    opened = inter["opening_sign"] * (float(arti.get_qpos()[index]) - inter["closed"])
    return meta, opened, moved_root, drift


@pytest.mark.parametrize("family,seed", SIM_CASES)
def test_family_loads_in_sapien_and_opens_when_driven(tmp_path, family, seed):
    folder = tmp_path / f"{family}-{seed}"
    art.write_articulated(family, seed, folder)
    meta, opened, moved_root, drift = _drive_open(folder)
    inter = meta["interactable"]
    if inter["type"] == "revolute":
        assert opened > 0.3, f"{family} seed {seed}: joint opened only {opened:.3f} rad"
    else:
        assert opened > 0.5 * abs(inter["open_target"] - inter["closed"]), f"drawer opened only {opened:.3f} m"
    assert drift < 1e-3, f"{family} seed {seed}: the closed joint drifted {drift:.4f} without a drive"
    assert moved_root < 1e-6


def test_variants_in_the_sim_cases_are_the_ones_meant():
    variants = {(f, s): art.generate_articulated(f, s) for f, s in SIM_CASES}
    left, right = variants[("door_cabinet", 0)], variants[("door_cabinet", 2)]
    assert left.params["variant"] == right.params["variant"] == "side"
    assert (left.opening_sign, right.opening_sign) == (-1, 1)
    assert variants[("door_cabinet", 10)].params["variant"] == "oven"
    assert {variants[("faucet", 0)].params["variant"], variants[("faucet", 3)].params["variant"]} == {"lift", "swing"}


@pytest.mark.parametrize("family", art.ARTICULATED_FAMILIES)
def test_output_files_and_metadata_are_consistent(tmp_path, family):
    for seed in range(6):
        folder = tmp_path / f"{family}-{seed}"
        meta = art.write_articulated(family, seed, folder)
        assert art.validate_articulation(meta) == []
        assert art.read_articulation(folder) == meta
        inter = meta["interactable"]
        lo, up = inter["lower"], inter["upper"]
        assert lo < up and lo <= inter["closed"] <= up and lo <= inter["open_target"] <= up
        delta = inter["opening_sign"] * (inter["open_target"] - inter["closed"])
        if inter["type"] == "revolute":
            assert inter["unit"] == "rad" and delta == pytest.approx(0.5)
        else:
            assert inter["unit"] == "m" and 0.05 <= delta <= 0.1 + 1e-12
        # object frame: bottom at z = 0, centred in x-y, hand-sized
        bbox = np.array(meta["bbox_obj_m"])
        assert bbox[0, 2] == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(bbox[0, :2], -bbox[1, :2], atol=1e-12)
        assert 0.05 <= (bbox[1] - bbox[0]).max() <= 0.40
        handle = np.array(inter["handle_pos_obj_m"])
        assert np.all(handle >= bbox[0] - 1e-9) and np.all(handle <= bbox[1] + 1e-9)
        assert np.isclose(np.linalg.norm(inter["handle_pull_dir_obj"]), 1.0)
        # collision-only URDF: per link an inertial and collision meshes, no visual tag anywhere
        robot = ET.parse(folder / art.URDF_FILE).getroot()
        assert robot.find(".//visual") is None
        for link in robot.findall("link"):
            assert link.find("inertial") is not None and link.findall("collision")
        for link in meta["links"]:
            mesh = trimesh.load(folder / link["mesh"], force="mesh", process=False)
            assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
            for rel in link["convex_parts"]:
                part = trimesh.load(folder / rel, force="mesh", process=False)
                assert part.volume == pytest.approx(part.convex_hull.volume, rel=1e-9)


def test_same_seed_same_files_other_seed_other_sizes(tmp_path):
    for family in art.ARTICULATED_FAMILIES:
        a, b, c = (tmp_path / f"{family}-{k}" for k in "abc")
        art.write_articulated(family, 7, a)
        art.write_articulated(family, 7, b)
        files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
        assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
        match, mismatch, errors = filecmp.cmpfiles(a, b, [str(f) for f in files], shallow=False)
        assert not mismatch and not errors
        meta_a = art.write_articulated(family, 7, a)
        meta_c = art.write_articulated(family, 8, c)
        assert meta_a["bbox_obj_m"] != meta_c["bbox_obj_m"]


def test_write_is_atomic_and_replaces_the_folder(tmp_path, monkeypatch):
    folder = tmp_path / "obj"
    art.write_articulated("drawer", 1, folder)
    (folder / "stale.txt").write_text("old")

    def boom(mesh, path):
        raise RuntimeError("disk full")

    monkeypatch.setattr(art_writer, "_write_obj", boom)
    with pytest.raises(RuntimeError):
        art.write_articulated("drawer", 2, folder)
    assert (folder / "stale.txt").exists()  # the old folder is untouched
    assert art.read_articulation(folder)["seed"] == 1
    with pytest.raises(RuntimeError):
        art.write_articulated("laptop", 2, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["obj"]  # no half folder, no temp left
    monkeypatch.undo()
    art.write_articulated("drawer", 2, folder)
    assert not (folder / "stale.txt").exists()


def test_bad_arguments_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown articulated family 'fridge'"):
        art.write_articulated("fridge", 0, tmp_path / "x")
    with pytest.raises(ValueError, match="seed is needed"):
        art.write_articulated("laptop", None, tmp_path / "x")
    obj = art.generate_articulated("laptop", 3)
    with pytest.raises(ValueError, match="seed 4 given"):
        art.write_articulated(obj, 4, tmp_path / "x")
    with pytest.raises(FileNotFoundError, match="articulation.json"):
        art.read_articulation(tmp_path)
    specs = art.articulated_specs(7, None, 0)
    assert [s["family"] for s in specs[:5]] == list(art.ARTICULATED_FAMILIES)
    assert specs == art.articulated_specs(7, None, 0)


def test_decompose_links_rewrites_parts_with_coacd_and_still_loads(tmp_path):
    folder = tmp_path / "box"
    art.write_articulated("lid_box", 2, folder)
    meta = art.decompose_links(folder, FAST_COACD, seed=0)
    assert meta["decomposition"]["method"] == "coacd"
    assert {l["convex_method"] for l in meta["links"]} <= {"coacd", "convex_hull"}
    body = meta["links"][0]
    assert len(body["convex_parts"]) >= 2  # an open box is not convex
    assert sorted(p.name for p in (folder / "meshes" / body["name"]).iterdir()) == [
        Path(p).name for p in body["convex_parts"]]
    urdf_files = [m.get("filename") for m in ET.parse(folder / art.URDF_FILE).getroot().iter("mesh")]
    assert urdf_files == [p for l in meta["links"] for p in l["convex_parts"]]
    _, opened, moved_root, _ = _drive_open(folder)
    assert opened > 0.3 and moved_root < 1e-6


# -- PartNet-Mobility ingest ---------------------------------------------------------------------

_URDF = """<?xml version="1.0"?>
<robot name="partnet_like">
  <link name="base"/>
  <link name="link_2">
    <visual name="body-a"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-1.obj"/></geometry></visual>
    <visual name="body-b"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-2.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-1.obj"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/original-2.obj"/></geometry></collision>
  </link>
  <link name="link_0">
    <visual><origin xyz="0.3 0 -0.3"/><geometry><mesh filename="textured_objs/original-3.obj"/></geometry></visual>
    <collision><origin xyz="0.3 0 -0.3"/><geometry><mesh filename="textured_objs/original-3.obj"/></geometry></collision>
  </link>
  <link name="link_1">
    <visual><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/{drawer_mesh}"/></geometry></visual>
  </link>
  <joint name="joint_0" type="revolute">
    <origin xyz="-0.3 0 0.3"/><axis xyz="0 1 0"/><child link="link_0"/><parent link="link_2"/>
    <limit lower="-1.5707963" upper="0.0"/>
  </joint>
  <joint name="joint_1" type="prismatic">
    <origin xyz="0 -0.2 0"/><axis xyz="0 0 -1"/><child link="link_1"/><parent link="link_2"/>
    <limit lower="0.0" upper="0.4"/>
  </joint>
  <joint name="joint_3" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/><child link="link_2"/><parent link="base"/>
  </joint>
</robot>
"""


def _partnet_folder(root: Path, drawer_mesh: str = "original-4.obj", urdf: str | None = None) -> Path:
    """A PartNet-Mobility style folder, Y-up meshes under a rotated fixed base joint as PartNet has:
    a cabinet body of two boxes (link_2), a door hinged on a vertical edge (link_0, its meshes
    offset by the hinge as in PartNet), and a flat sheet drawer front (link_1, visual only)."""
    tex = root / "textured_objs"
    tex.mkdir(parents=True)
    trimesh.creation.box((0.6, 1.0, 0.05)).apply_translation((0, 0, -0.25)).export(tex / "original-1.obj")
    trimesh.creation.box((0.6, 1.0, 0.05)).apply_translation((0, 0, 0.25)).export(tex / "original-2.obj")
    trimesh.creation.box((0.6, 1.0, 0.04)).apply_translation((0, 0, 0.3)).export(tex / "original-3.obj")
    sheet = trimesh.Trimesh([[-0.2, -0.1, 0.2], [0.2, -0.1, 0.2], [0.2, 0.1, 0.2], [-0.2, 0.1, 0.2]],
                            [[0, 1, 2], [0, 2, 3]])
    sheet.export(tex / "original-4.obj")
    (root / "mobility.urdf").write_text(urdf if urdf is not None else _URDF.replace("{drawer_mesh}", drawer_mesh))
    return root


def test_ingest_partnet_folder(tmp_path):
    src = _partnet_folder(tmp_path / "partnet")
    out = tmp_path / "out"
    meta = art.ingest_partnet(src, out, target_extent_m=0.3, decompose="coacd", coacd_params=FAST_COACD)
    assert art.read_articulation(out) == meta
    robot = ET.parse(out / art.URDF_FILE).getroot()
    assert robot.find(".//visual") is None
    inter = meta["interactable"]
    assert inter["joint"] == "joint_0" and inter["link"] == "link_0" and inter["type"] == "revolute"
    # PartNet's Y-up hinge axis becomes vertical through the rotated base joint
    assert np.allclose(np.abs(inter["axis_obj"]), [0, 0, 1], atol=1e-9)
    # the range [-pi/2, 0] opens towards negative angles
    assert inter["closed"] == 0.0 and inter["opening_sign"] == -1 and inter["open_target"] == pytest.approx(-0.5)
    bbox = np.array(meta["bbox_obj_m"])
    assert (bbox[1] - bbox[0]).max() == pytest.approx(0.3, rel=0.02)
    assert bbox[0, 2] == pytest.approx(0.0, abs=1e-9) and np.allclose(bbox[0, :2], -bbox[1, :2], atol=1e-9)
    # the heuristic handle is on the door's free edge: as far from the hinge as the door is wide
    handle, origin = np.array(inter["handle_pos_obj_m"]), np.array(inter["origin_obj_m"])
    # (the door is 0.6 wide, the object 1.0 tall in input units, scaled by 0.3)
    assert np.linalg.norm((handle - origin)[:2]) == pytest.approx(0.6 * 0.3, rel=0.05)
    links = {l["name"]: l for l in meta["links"]}
    assert links["base"]["mesh"] is None and links["base"]["geometry"] == "none"
    assert links["link_2"]["geometry"] == "watertight"
    assert links["link_1"]["geometry"] == "convex_hull"  # a flat sheet cannot be repaired: thickened hull
    for name in ("link_0", "link_1", "link_2"):
        mesh = trimesh.load(out / links[name]["mesh"], force="mesh", process=False)
        assert mesh.is_watertight and mesh.volume > 0
        assert links[name]["convex_parts"]
    assert meta["params"]["geometry_source"] == {"base": "none", "link_2": "collision", "link_0": "collision",
                                                 "link_1": "visual"}
    _, opened, moved_root, drift = _drive_open(out)
    assert opened > 0.3 and moved_root < 1e-6 and drift < 1e-3


def test_ingest_named_prismatic_joint_is_scaled(tmp_path):
    src = _partnet_folder(tmp_path / "partnet")
    meta = art.ingest_partnet(src, tmp_path / "out", joint_name="joint_1", scale=0.25, decompose="hull")
    inter = meta["interactable"]
    assert inter["type"] == "prismatic" and inter["unit"] == "m"
    assert inter["upper"] == pytest.approx(0.4 * 0.25) and inter["open_target"] == pytest.approx(0.08)
    assert np.allclose(np.abs(inter["axis_obj"]), [1, 0, 0], atol=1e-9)  # PartNet z -> object x
    assert meta["params"]["scale"] == 0.25
    _, opened, moved_root, _ = _drive_open(tmp_path / "out")
    assert opened > 0.04 and moved_root < 1e-6


def test_ingest_bad_input_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="folder does not exist"):
        art.ingest_partnet(tmp_path / "nowhere", tmp_path / "o")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty/mobility\.urdf"):
        art.ingest_partnet(tmp_path / "empty", tmp_path / "o")

    bad_xml = _partnet_folder(tmp_path / "xml", urdf="<robot><link name='a'></robot")
    with pytest.raises(DescriptionError, match=r"xml/mobility\.urdf: description: XML syntax error"):
        art.ingest_partnet(bad_xml, tmp_path / "o")

    missing = _partnet_folder(tmp_path / "mesh", drawer_mesh="gone.obj")
    with pytest.raises(DescriptionError, match=r"mesh/mobility\.urdf: description: link 'link_1': mesh file "
                                               r"'textured_objs/gone\.obj' not found"):
        art.ingest_partnet(missing, tmp_path / "o", decompose="hull")

    fixed_only = _URDF.replace("{drawer_mesh}", "original-4.obj").replace('type="revolute"', 'type="fixed"')
    fixed_only = fixed_only.replace('type="prismatic"', 'type="continuous"')
    no_joint = _partnet_folder(tmp_path / "fixed", urdf=fixed_only)
    with pytest.raises(ValueError, match=r"fixed/mobility\.urdf: no movable joint"):
        art.ingest_partnet(no_joint, tmp_path / "o", decompose="hull")

    good = _partnet_folder(tmp_path / "good")
    with pytest.raises(ValueError, match=r"joint 'joint_9' is not a revolute/prismatic joint"):
        art.ingest_partnet(good, tmp_path / "o", joint_name="joint_9")
    assert not (tmp_path / "o").exists()


def test_cli_ingests_a_partnet_folder(tmp_path):
    """The DAG's step (``python -m dexdata.assets articulated --partnet``) writes a loadable folder."""
    from dexdata.assets.__main__ import main

    src = _partnet_folder(tmp_path / "src")
    out = tmp_path / "art-pn_src-0000"
    assert main(["articulated", "--partnet", str(src), "--seed", "0", "--out", str(out)]) == 0
    meta = art.read_articulation(out)
    assert meta["interactable"]["type"] in ("revolute", "prismatic")
    _, joint = load_articulated(make_scene(SimParams()), out)
    assert joint.name == meta["interactable"]["joint"]
    with pytest.raises(ValueError, match="exactly one"):
        main(["articulated", "--seed", "0", "--out", str(tmp_path / "x")])
