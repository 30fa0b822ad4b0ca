"""The hand steps of the asset stage on the real hands: model, spheres, contacts, index, CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from dexdata.hands import schema
from dexdata.config import REPO_ROOT, load_config
from dexdata.errors import HandDescriptionError
from dexdata.hands import stage as hand_stage
from dexdata.hands.index import build_hands_index
from dexdata.hands.kinematics import HandKinematics

CFG = load_config()
REGISTRY = CFG["hands"]["registry"]
DOF = {"shadow": 22, "inspire": 6, "ability": 6, "allegro": 16, "leap": 16}


@pytest.fixture(scope="module")
def built(hand_assets):
    """inspire and allegro built through every hand step (session-shared)."""
    return {hand: hand_assets(hand) for hand in ("inspire", "allegro")}


@pytest.mark.parametrize("hand", sorted(DOF))
def test_every_configured_hand_builds_a_model(hand, tmp_path):
    info = hand_stage.build_hand_model(hand, REGISTRY[hand], REPO_ROOT, tmp_path / "model")
    assert info["num_dof"] == DOF[hand]
    text = (tmp_path / "model" / hand_stage.SIM_FLOATING_URDF).read_text()
    assert "<mimic" not in text and "<visual" not in text
    assert text.count("floating_") >= 6


def test_sphere_tables_and_report(built):
    for hand, d in built.items():
        spheres = pq.read_table(d / "spheres" / hand_stage.SPHERES_FILE)
        report = pq.read_table(d / "spheres" / hand_stage.FIT_REPORT_FILE).to_pandas()
        assert not schema.validate_table(spheres, schema.HAND_SPHERES)
        assert (np.array(spheres.column("radius_m").to_pylist()) > 0).all()
        assert (d / "spheres" / hand_stage.SPHERES_PNG).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        md = (d / "spheres" / hand_stage.FIT_REPORT_MD).read_text()
        assert all(link in md for link in report["link"])
        # finger links (small, convex-ish) meet the targets; a large palm may not, and is reported
        fingers = report[~report["link"].isin([REGISTRY[hand]["palm_link"]])]
        assert (fingers["coverage"] >= 0.95).mean() >= 0.9, fingers
        assert (fingers["overshoot_p95_m"] <= 0.003).all(), fingers


def _chain(model, spec, tip):
    return hand_stage.finger_links(model, dataclasses.replace(spec, fingertips=(tip,)))


def test_contacts_lie_on_the_palmar_side(built):
    """In the world frame, non-thumb finger contacts face where the palm faces."""
    for hand, d in built.items():
        spec, model, _ = hand_stage.load_model_dir(d / "model")
        table = pq.read_table(d / "contacts" / hand_stage.CONTACTS_FILE)
        assert not schema.validate_table(table, schema.HAND_CONTACTS)
        rows = table.to_pandas()
        kin = HandKinematics(model, dtype=torch.float64)
        poses = kin.link_poses(hand_stage.reference_configuration(kin))[0].numpy()
        index = {n: i for i, n in enumerate(kin.link_names)}
        palm_dir_link = hand_stage.palm_direction(model, spec)
        palm_dir_world = poses[index[spec.palm_link]][:3, :3] @ palm_dir_link
        excluded = set(_chain(model, spec, spec.thumb_tip)) | {spec.palm_link}
        fingers = rows[~rows["link"].isin(excluded)]
        assert len(fingers) > 0
        normals_world = np.stack([poses[index[link]][:3, :3] @ np.asarray(n)
                                  for link, n in zip(fingers["link"], fingers["normal_link"])])
        agree = normals_world @ palm_dir_world
        assert (agree > 0).mean() > 0.9, (hand, agree)
        # every finger (thumb included) has contact candidates somewhere on its chain
        for tip in spec.fingertips:
            assert set(_chain(model, spec, tip)) & set(rows["link"]), (hand, tip)
        # the palm gets candidates facing its palmar direction
        palm_rows = rows[rows["link"] == spec.palm_link]
        assert len(palm_rows) > 0
        n_palm = np.stack(palm_rows["normal_link"].to_numpy())
        assert (n_palm @ palm_dir_link >= CFG["hands"]["contacts"]["min_cos"] - 1e-6).all()


def test_the_index_command_imports_no_torch_warp_or_trimesh():
    """``python -m dexdata.hands index`` (the index_hands job) reads tables and JSON only:
    dexdata.hands.index leaves the model, sphere and contact steps' torch and warp to
    dexdata.hands.stage (the probe's control)."""
    heavy = ("torch", "warp", "trimesh")
    probe = "import json, sys\n{}\nprint(json.dumps(sorted(m for m in {!r} if m in sys.modules)))"
    loaded = [json.loads(subprocess.run([sys.executable, "-c", probe.format(code, heavy)], capture_output=True,
                                        text=True, check=True).stdout.splitlines()[-1])
              for code in ("import dexdata.hands.__main__, dexdata.hands.index", "import dexdata.hands.stage")]
    assert loaded == [[], sorted(heavy)], loaded


def test_hands_index_and_cli(built, tmp_path):
    hands = sorted(built)
    out = tmp_path / "assets" / "hands.parquet"
    build_hands_index(hands, {h: REGISTRY[h]["license"] for h in hands},
                      [built[h] / "model" for h in hands], [built[h] / "spheres" for h in hands],
                      [built[h] / "contacts" for h in hands], out)
    table = pq.read_table(out)
    assert not schema.validate_table(table, schema.HANDS)
    rows = {r["hand"]: r for r in table.to_pylist()}
    assert rows["allegro"]["num_dof"] == 16 and rows["inspire"]["num_dof"] == 6
    assert rows["inspire"]["num_spheres"] > 10 * 5
    overlay = tmp_path / "o.yaml"
    overlay.write_text(f"workdir: {tmp_path}\n")
    res = subprocess.run([sys.executable, "-m", "dexdata.cli", "hands", "--config", str(overlay)],
                         capture_output=True, text=True, check=True)
    lines = {line.split()[0]: line.split() for line in res.stdout.splitlines()[2:] if line.strip()}
    assert lines["allegro"][2] == "16" and lines["allegro"][5] == str(rows["allegro"]["num_spheres"])
    assert lines["shadow"][2] == "22" and lines["shadow"][5] == "-"  # not built in this folder
    version = subprocess.run([sys.executable, "-m", "dexdata.cli", "--version"], capture_output=True, text=True)
    assert version.stdout.startswith("dexdata ")


def test_broken_urdf_fails_with_file_and_joint(tmp_path):
    from dexdata.hands.registry import resolve_description

    src = resolve_description(REGISTRY["inspire"]["description"])
    text = src.read_text().replace('<parent link="right_hand_hand_base_link"', '<parent link="no_such_link"', 1)
    (tmp_path / "urdf").mkdir()
    broken = tmp_path / "urdf" / "broken.urdf"
    broken.write_text(text)
    # meshes are referenced as ../meshes/... relative to the URDF: link them
    (tmp_path / "meshes").symlink_to(src.parent.parent / "meshes")
    entry = {**REGISTRY["inspire"], "description": str(broken)}
    with pytest.raises(HandDescriptionError) as e:
        hand_stage.build_hand_model("inspire", entry, REPO_ROOT, tmp_path / "model")
    assert "broken.urdf" in str(e.value) and "no_such_link" in str(e.value)
    assert not (tmp_path / "model").exists()
    # through the step's command line: one clear line, exit code 1
    res = subprocess.run([sys.executable, "-m", "dexdata.hands", "model", "--name", "inspire",
                          "--entry", json.dumps(entry), "--base-dir", str(REPO_ROOT), "--out", str(tmp_path / "m")],
                         capture_output=True, text=True)
    assert res.returncode == 1 and "broken.urdf" in res.stderr and "Traceback" not in res.stderr


def test_contacts_entry_point_compiles_into_the_given_kernel_cache(built, tmp_path):
    """`python -m dexdata.hands contacts` (find_hand_contacts' shell line) initialises warp with
    its --kernel-cache before the step's first kernel launch (surface sampling, mesh queries),
    not lazily with warp's own default folder; its table is the in-process build's."""
    cache, out = tmp_path / "kernels", tmp_path / "contacts"
    res = subprocess.run([sys.executable, "-m", "dexdata.hands", "contacts", "--model-dir",
                          str(built["inspire"] / "model"), "--contacts", json.dumps(CFG["hands"]["contacts"]),
                          "--seed", "0", "--kernel-cache", str(cache), "--out", str(out)],
                         capture_output=True, text=True)
    log = res.stdout + res.stderr
    assert res.returncode == 0, log[-3000:]
    # warp's start-up banner names the folder it caches kernels in: this one, and no other
    banner = log.split("Kernel cache:", 1)[1].split()[0]
    assert banner.startswith(str(cache.resolve())), log[-3000:]
    assert log.count("Kernel cache:") == 1
    assert any(p.is_file() for p in cache.rglob("*")), "no kernel compiled or loaded into the given cache"
    a, b = (pq.read_table(d / hand_stage.CONTACTS_FILE) for d in (out, built["inspire"] / "contacts"))
    assert a.equals(b)
