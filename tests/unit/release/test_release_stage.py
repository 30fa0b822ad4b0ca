"""Release building on small real round datasets: the layout, the dataset card, Croissant 1.1
metadata (checked with mlcroissant, records read back), loading through pyarrow, pandas and
Hugging Face ``datasets``, byte-identical rebuilds, immutability, verify catching a flipped byte."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from _release_inputs import HANDS, NUM_FRAMES, OBJECTS, _round_dataset, make_inputs
from _release_inputs import build as _build
from dexdata.release import load_release, release_info, verify_release
from dexdata.release.schema import TRAJECTORY, trajectory_frames
from dexdata.release.stage import ReleaseError


@pytest.fixture
def inputs(tmp_path):
    return make_inputs(tmp_path)


def test_release_layout_counts_and_loading(tmp_path, inputs):
    receipt = _build(tmp_path, inputs)
    rel = Path(receipt["path"])
    assert rel == tmp_path / "releases" / "test-release" / "0.1.0" and receipt["written"]
    assert verify_release(rel) == []
    names = sorted(p.relative_to(rel).as_posix() for p in rel.rglob("*") if p.is_file())
    assert names == ["README.md", "SHA256SUMS", "croissant.json", "data/lift/ability/part-00000.parquet",
                     "data/lift/inspire/part-00000.parquet", "meta/info.json", "meta/manifest.json", "report.html"]
    info = release_info(rel)
    assert info["counts"]["by_task_hand"] == {"lift/ability": 6, "lift/inspire": 8}
    assert info["counts"]["by_split"]["lift/inspire/train"] == 4 and info["counts"]["by_round"]["lift/inspire/1"] == 4
    assert info["format_version"] == "2.0" and "trajectory" not in info["features"]
    assert info["features"][TRAJECTORY]["per"]["lift/inspire"]["shape"] == [8, NUM_FRAMES]  # [N_DOF, N_frames]
    assert info["features"][TRAJECTORY]["layout"].startswith("joint-major")
    # pyarrow dataset and pandas: the values are the round dataset's
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    src = inputs["datasets"]["inspire"].to_pandas().set_index("demo_id")
    assert len(frame) == 8 and list(frame["demo_id"]) == sorted("lift/" + d for d in src.index)
    row = frame.iloc[0]
    orig = src.loc[row["demo_id"].removeprefix("lift/")]
    np.testing.assert_array_equal(np.stack(row[TRAJECTORY]).T, np.stack(orig["frames"]))  # one series per DoF
    np.testing.assert_array_equal(trajectory_frames(row), np.stack(orig["frames"]))
    assert row["split"] == OBJECTS[row["object_id"]] and row["e_task"] == orig["e_fc"]
    both = load_release(rel)
    assert both.count_rows() == 14 and TRAJECTORY not in both.schema.names
    part = pq.ParquetFile(rel / "data" / "lift" / "inspire" / "part-00000.parquet")
    assert part.metadata.num_row_groups == 2  # rows_per_group 4
    assert json.loads(part.schema_arrow.metadata[b"dexdata.joint_names"]) == {"inspire": ["j1", "j2"]}
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert set(manifest["files_sha256"]) == set(names) - {"meta/manifest.json", "SHA256SUMS"}
    assert manifest["rounds"][0]["hand"] == "ability" and manifest["seed"] == 0


def test_dataset_card_front_matter(tmp_path, inputs):
    rel = Path(_build(tmp_path, inputs)["path"])
    text = (rel / "README.md").read_text()
    assert text.startswith("---\n")
    front = yaml.safe_load(text.split("---\n")[1])
    # the strictest part: the ability hand's licence text is not recognised, so no licence
    assert front["license"] == "unknown" and "inspire hand model: CC BY-NC-SA 4.0" in front["license_details"]
    assert front["configs"] == [
        {"config_name": "lift-ability", "default": True,
         "data_files": [{"split": "full", "path": "data/lift/ability/part-*.parquet"}]},
        {"config_name": "lift-inspire", "data_files": [{"split": "full", "path": "data/lift/inspire/part-*.parquet"}]}]
    assert "| lift/inspire | 8 |" in text


def test_croissant_metadata_fields_and_checksums(tmp_path, inputs):
    rel = Path(_build(tmp_path, inputs)["path"])
    doc = json.loads((rel / "croissant.json").read_text())
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert doc["conformsTo"] == "http://mlcommons.org/croissant/1.1" and doc["@type"] == "sc:Dataset"
    assert doc["name"] == "test-release" and doc["version"] == "0.1.0"
    assert any("CC BY-NC-SA 4.0" in lic for lic in doc["license"])
    objects = {d["contentUrl"]: d for d in doc["distribution"] if d["@type"] == "cr:FileObject"}
    assert set(objects) == {k for k in manifest["files_sha256"] if k.startswith("data/")}
    for path, obj in objects.items():
        assert obj["sha256"] == manifest["files_sha256"][path] and obj["encodingFormat"] == "application/x-parquet"
    sets = {r["@id"]: r for r in doc["recordSet"]}
    assert set(sets) == {"lift/inspire", "lift/ability"}
    fields = {f["name"]: f for f in sets["lift/inspire"]["field"]}
    assert "trajectory" not in fields  # format 2.x: joint-major, N_DOF x N_frames
    assert fields[TRAJECTORY]["isArray"] and fields[TRAJECTORY]["arrayShape"] == f"8,{NUM_FRAMES}"
    assert fields[TRAJECTORY]["dataType"] == "cr:Float32" and "one series per DoF" in fields[TRAJECTORY]["description"]
    assert fields["key_joint_pos_rad"]["arrayShape"] == "2" and fields["demo_id"]["dataType"] == "sc:Text"
    assert fields["object_pos_world_m"]["arrayShape"] == "3" and fields["round"]["dataType"] == "cr:Int32"
    # a tampered checksum in croissant.json is caught by verify
    doc["distribution"][0]["sha256"] = "0" * 64
    (rel / "croissant.json").write_text(json.dumps(doc))
    problems = verify_release(rel)
    assert any("croissant.json: sha256 of" in p for p in problems)


def test_croissant_loads_with_mlcroissant(tmp_path, inputs):
    mlc = pytest.importorskip("mlcroissant")
    rel = Path(_build(tmp_path, inputs)["path"])
    ds = mlc.Dataset(jsonld=str(rel / "croissant.json"))
    records = list(ds.records(record_set="lift/inspire"))
    assert len(records) == 8
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    got = sorted(r["lift/inspire/demo_id"].decode() for r in records)
    assert got == sorted(frame["demo_id"])
    first = next(r for r in records if r["lift/inspire/demo_id"].decode() == frame["demo_id"].iloc[0])
    np.testing.assert_allclose(np.asarray(first["lift/inspire/key_joint_pos_rad"], np.float32),
                               frame["key_joint_pos_rad"].iloc[0])


def test_hugging_face_datasets_loads_the_parquet_files(tmp_path, inputs):
    datasets = pytest.importorskip("datasets")
    rel = Path(_build(tmp_path, inputs)["path"])
    files = sorted(str(p) for p in (rel / "data" / "lift" / "inspire").glob("part-*.parquet"))
    ds = datasets.load_dataset("parquet", data_files=files, split="train", cache_dir=str(tmp_path / "hf-cache"))
    assert ds.num_rows == 8 and TRAJECTORY in ds.column_names
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    assert ds["demo_id"] == list(frame["demo_id"])
    np.testing.assert_array_equal(np.asarray(ds[0][TRAJECTORY], np.float32), np.stack(frame[TRAJECTORY].iloc[0]))
    np.testing.assert_array_equal(np.asarray(ds[0][TRAJECTORY], np.float32).T, trajectory_frames(frame.iloc[0]))
    # through the dataset card's configs: one per task and hand, split "full"
    by_card = datasets.load_dataset(str(rel), "lift-inspire", split="full", cache_dir=str(tmp_path / "hf-cache"))
    assert by_card["demo_id"] == list(frame["demo_id"])
    assert datasets.load_dataset(str(rel), split="full", cache_dir=str(tmp_path / "hf-cache")).num_rows == 6  # default


def test_rebuild_from_the_same_inputs_is_byte_identical(tmp_path, inputs):
    a = Path(_build(tmp_path, inputs, root="a")["path"])
    b = Path(_build(tmp_path, inputs, root="b")["path"])
    for name in ("data/lift/inspire/part-00000.parquet", "data/lift/ability/part-00000.parquet", "meta/info.json",
                 "croissant.json", "README.md", "report.html"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_published_version_is_immutable(tmp_path, inputs):
    first = _build(tmp_path, inputs)
    rel = Path(first["path"])
    before = {p: p.read_bytes() for p in rel.rglob("*") if p.is_file()}
    again = _build(tmp_path, inputs)
    assert not again["written"] and again["content_sha256"] == first["content_sha256"]
    assert again["derived_differ"] == []
    assert {p: p.read_bytes() for p in rel.rglob("*") if p.is_file()} == before
    # new metadata, same content: still a no-op (the published card and croissant.json stay), named
    moved = _build(tmp_path, inputs, url="https://example.org/moved")
    assert not moved["written"] and moved["derived_differ"] == ["README.md", "croissant.json"]
    assert {p: p.read_bytes() for p in rel.rglob("*") if p.is_file()} == before
    with pytest.raises(ReleaseError, match="bump release.version"):
        _build(tmp_path, inputs, rows_per_file=3)
    assert {p: p.read_bytes() for p in rel.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in rel.parent.iterdir()) == ["0.1.0"]  # no temp folder left
    newer = _build(tmp_path, inputs, version="0.2.0", rows_per_file=3)
    assert newer["written"] and verify_release(newer["path"]) == []


def test_verify_catches_a_flipped_byte(tmp_path, inputs):
    rel = Path(_build(tmp_path, inputs)["path"])
    bad = tmp_path / "bad"
    shutil.copytree(rel, bad)
    part = bad / "data" / "lift" / "inspire" / "part-00000.parquet"
    data = bytearray(part.read_bytes())
    data[len(data) // 2] ^= 0x01
    part.write_bytes(bytes(data))
    problems = verify_release(bad)
    assert any("part-00000.parquet: sha256 differs" in p for p in problems)
    assert not any("content sha256 differs" in p for p in problems)  # the manifest itself is intact
    (bad / "meta" / "info.json").unlink()
    assert any("info.json: listed in the manifest but missing" in p for p in verify_release(bad))


def test_croissant_validates_without_warnings(tmp_path, inputs):
    mlc = pytest.importorskip("mlcroissant")
    rel = Path(_build(tmp_path, inputs, date_published="2026-12-01", url="https://example.org/d")["path"])
    ds = mlc.Dataset(jsonld=str(rel / "croissant.json"))
    assert not ds.metadata.ctx.issues.errors and not ds.metadata.ctx.issues.warnings
    doc = json.loads((rel / "croissant.json").read_text())
    assert doc["datePublished"] == "2026-12-01" and doc["url"] == "https://example.org/d"
    assert doc["citeAs"].startswith("@misc{test-release-0_1_0") and doc["citeAs"] in (rel / "README.md").read_text()


def test_verify_and_info_commands(tmp_path, inputs, capsys):
    from dexdata.cli import main

    rel = Path(_build(tmp_path, inputs)["path"])
    assert main(["verify", str(rel)]) == 0
    assert capsys.readouterr().out.strip().endswith(": verified")
    assert main(["info", str(rel)]) == 0
    out = capsys.readouterr().out
    assert "test-release 0.1.0" in out and "14 demonstrations" in out
    assert any(line.split() == ["lift/inspire", "8"] for line in out.splitlines())
    part = rel / "data" / "lift" / "ability" / "part-00000.parquet"
    data = bytearray(part.read_bytes())
    data[100] ^= 0xFF
    part.write_bytes(bytes(data))
    assert main(["verify", str(rel)]) == 1
    out = capsys.readouterr().out
    assert f"{part}: sha256 differs from the manifest" in out and "1 problem(s)" in out
    assert main(["verify", str(tmp_path / "nowhere")]) == 1
    assert "no meta/manifest.json" in capsys.readouterr().err


def test_bad_inputs_name_the_file_and_publish_nothing(tmp_path, inputs):
    dataset = inputs["work"] / "generate" / "inspire" / "round-1" / "dataset.parquet"
    good = dataset.read_bytes()
    dataset.write_bytes(b"not parquet at all")
    with pytest.raises(ReleaseError, match=f"{dataset}: round dataset is not a readable Parquet file"):
        _build(tmp_path, inputs)
    table = pq.read_table(pa.BufferReader(good))
    pq.write_table(table.replace_schema_metadata({}), dataset)
    with pytest.raises(ReleaseError, match=f"{dataset}: no dexdata.joint_names"):
        _build(tmp_path, inputs)
    dataset.unlink()
    with pytest.raises(ReleaseError, match=f"{dataset}: round dataset is missing"):
        _build(tmp_path, inputs)
    root = tmp_path / "releases" / "test-release"
    assert not root.exists() or list(root.iterdir()) == []  # nothing published, no temp folder left


def test_a_failed_or_killed_build_leaves_nothing_a_later_build_trusts(tmp_path, inputs, monkeypatch):
    import dexdata.release.stage as build

    def broken(*args, **kwargs):
        raise RuntimeError("killed while writing report.html")

    monkeypatch.setattr(build, "write_report", broken)
    with pytest.raises(RuntimeError, match="killed"):
        _build(tmp_path, inputs)
    parent = tmp_path / "releases" / "test-release"
    assert list(parent.iterdir()) == []  # no version folder, no temp folder
    monkeypatch.undo()
    # a SIGKILL leaves its dot-prefixed temp folder behind: the next build ignores it
    stale = parent / ".0.1.0.abcdef.tmp"
    (stale / "data").mkdir(parents=True)
    (stale / "data" / "half.parquet").write_bytes(b"PAR1")
    receipt = _build(tmp_path, inputs)
    assert receipt["written"] and verify_release(receipt["path"]) == []
    newer = _build(tmp_path, inputs, version="0.2.0")
    manifest = json.loads((Path(newer["path"]) / "meta" / "manifest.json").read_text())
    assert manifest["previous_release"] == "0.1.0"


def test_engine_labels_reach_the_release_as_format_2_1(tmp_path, inputs):
    """simulate.require: every engine's verdict and displacement are release columns (format 2.1);
    the default inputs stay format 2.0 without them (the other tests)."""
    from dexdata.release.schema import ENGINE_FIELDS
    from dexdata.sim.schema import articulation_results_schema

    work = inputs["work"]
    for k, (hand, joints) in enumerate(sorted(HANDS.items())):
        _round_dataset(work / "generate" / hand / "round-1" / "dataset.parquet", hand, joints, 6 + 2 * k, k, True)
    rel = Path(_build(tmp_path, inputs, root="labelled")["path"])
    info = json.loads((rel / "meta" / "info.json").read_text())
    assert info["format_version"] == "2.1" and "engine_success" in info["features"]
    assert not verify_release(rel)
    frame = load_release(rel, task="lift", hand="inspire", as_pandas=True)
    names = [f.name for f in ENGINE_FIELDS]
    assert list(frame.columns[-len(names):]) == names
    row = frame.iloc[0]
    assert list(row["engines"]) == ["sapien", "mujoco"] and list(row["engine_success"]) == [True, True]
    assert np.isnan(list(row["engine_opening"])).all() and len(row["engine_opening"]) == 2
    src = inputs["datasets"]["inspire"]  # (the 1.0 table: same rows, same displacements seed)
    assert len(frame) == src.num_rows
    doc = json.loads((rel / "croissant.json").read_text())
    fields = {f["name"]: f for f in next(r for r in doc["recordSet"] if r["@id"] == "lift/inspire")["field"]}
    assert fields["engine_object_displacement_world_m"]["arrayShape"] == "-1,3"
    assert fields["engine_success"]["dataType"] == "sc:Boolean"
    mlc = pytest.importorskip("mlcroissant")
    ds = mlc.Dataset(jsonld=str(rel / "croissant.json"))
    assert not ds.metadata.ctx.issues.errors
    records = list(ds.records(record_set="lift/inspire"))
    first = next(r for r in records if r["lift/inspire/demo_id"].decode() == frame["demo_id"].iloc[0])
    np.testing.assert_allclose(np.asarray(first["lift/inspire/engine_lift_height_m"], np.float64),
                               list(row["engine_lift_height_m"]))
    datasets = pytest.importorskip("datasets")
    hf = datasets.load_dataset(str(rel), "lift-inspire", split="full", cache_dir=str(tmp_path / "hf-cache"))
    assert hf[0]["engines"] == ["sapien", "mujoco"] and hf["demo_id"] == list(frame["demo_id"])
    # an input of another config (no labels) next to labelled ones is refused
    _round_dataset(work / "generate" / "ability" / "round-1" / "dataset.parquet", "ability", HANDS["ability"], 6, 0)
    with pytest.raises(ReleaseError, match="engine label columns"):
        _build(tmp_path, inputs, root="mixed")
    assert articulation_results_schema().metadata[b"dexdata.schema_version"] == b"1.0"


def test_articulation_rows_carry_the_engine_labels(tmp_path):
    """The articulation labels of simulate.require: kept rows are those every required engine
    opened (the table's success), with each engine's opening; the lift-only quantities are NaN."""
    from dexdata.release.stage import articulation_rows
    from dexdata.release.schema import ENGINE_FIELDS

    joints, frames = ["j1", "j2"], ["x", "y", "z", "a", "b", "c", "j1", "j2"]
    key = {"object_id": ["art-drawer-0000"] * 2, "hand": ["inspire"] * 2, "grasp_id": [0, 1]}
    seed = pa.table({**key, "root_pos_world_m": [[0.0, 0.0, 0.1]] * 2,
                     "root_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * 2, "joint_pos_rad": [[0.1, 0.2]] * 2,
                     **{e: [0.01, 0.02] for e in ("e_tws", "e_dis", "e_sdf", "e_self", "e_joint")}},
                    metadata={"dexdata.joint_names": json.dumps({"inspire": joints})})
    traj = pa.table({**key, "frames": pa.array([[[0.0] * 8] * NUM_FRAMES] * 2,
                                               pa.list_(pa.list_(pa.float32(), 8), NUM_FRAMES)),
                     "key_frame": [2, 2], "control_hz": [25.0, 25.0],
                     "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * 2,
                     "object_pos_world_m": [[0.0, 0.0, 0.0]] * 2, "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * 2},
                    metadata={"dexdata.frame_names": json.dumps({"inspire": frames})})
    sim = pa.table({**key, "success": [True, False], "joint_name": ["slide"] * 2, "opening": [0.12, 0.11],
                    "num_contact_fingers": [3, 2], "engines": [["sapien", "mujoco"]] * 2,
                    "engine_success": [[True, True], [True, False]], "engine_failure_reason": [["ok", "ok"],
                                                                                              ["ok", "not_opened"]],
                    "engine_opening": [[0.12, 0.105], [0.11, 0.02]]})
    paths = []
    for name, t in (("seed", seed), ("traj", traj), ("sim", sim)):
        pq.write_table(t, tmp_path / f"{name}.parquet")
        paths.append(tmp_path / f"{name}.parquet")
    table, layout = articulation_rows(*paths, 0.25)
    assert layout["engine_labels"] and table.schema.metadata[b"dexdata.format_version"] == b"2.1"
    assert table.column_names[-len(ENGINE_FIELDS):] == [f.name for f in ENGINE_FIELDS]
    (row,) = table.to_pylist()  # grasp 1: MuJoCo did not open it -> not released
    assert row["engine_opening"] == [0.12, 0.105] and row["engine_failure_reason"] == ["ok", "ok"]
    assert np.isnan(row["engine_object_displacement_world_m"]).all() and len(row["engine_lift_height_m"]) == 2
