"""Storage of a release's data files (dexdata.release.schema.write_options, stage.write_parts): the
chosen encodings are the ones in the files, the trajectory is stored joint-major (format 2.x,
``trajectory_by_dof``) and every column reads back bit-identical to the rows that were written
(pyarrow, load_release, Hugging Face ``datasets``), vectors are fixed-size lists, Parquet page
checksums catch a flipped byte, and a key pose of the wrong width is a clear error; a release of
format 1.x (frame-major ``trajectory``) still loads with the same frames; the storage benchmark's
resampling and lossless check (benchmarks/release.py --storage)."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dexdata.generate import schema as gen_schema
from dexdata.release import load_release, verify_release
from dexdata.release import schema as rel_schema
from dexdata.release.checksums import content_digest, sha256_file, write_checksums
from dexdata.release.schema import TRAJECTORY, trajectory_frames
from dexdata.release.stage import ReleaseError, build_release, lift_rows

JOINTS = ["j1", "j2", "j3"]
FRAMES = ["x", "y", "z", "a", "b", "c", *JOINTS]
NUM_FRAMES = 16
OBJECTS = {"proc-box-0000": "train", "proc-cyl-0001": "test"}


def _trajectories(rng: np.random.Generator, rows: int) -> np.ndarray:
    """(rows, NUM_FRAMES, 9) float32 like the planner's: linear approach, hold, closing, lift, with
    the float values a bit-exact round trip must keep (-0.0, a subnormal, NaN with a payload, inf)."""
    start, key = rng.normal(0, 0.2, (rows, 1, len(FRAMES))), rng.normal(0, 0.5, (rows, 1, len(FRAMES)))
    ramp = np.linspace(0.0, 1.0, NUM_FRAMES // 2)[None, :, None]
    traj = np.concatenate([start + (key - start) * ramp, np.repeat(key, NUM_FRAMES // 2, axis=1)], axis=1)
    traj = traj.astype(np.float32)
    traj[0, -1, 3:6] = -0.0
    traj[1, 0, 0] = np.float32(1e-40)  # subnormal
    traj[2, 0, 1] = np.array([0x7FC00123], np.uint32).view(np.float32)[0]  # NaN with a payload
    traj[3, 0, 2] = np.inf
    return traj


def _round_dataset(path: Path, rows: int, joint_widths: list[int] | None = None, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    schema = gen_schema.dataset_schema("inspire", JOINTS, FRAMES, NUM_FRAMES)
    objects = sorted(OBJECTS)
    widths = joint_widths or [len(JOINTS)] * rows
    cols = {
        "object_id": [objects[i % 2] for i in range(rows)], "scale_m": [0.08] * rows,
        "pose_id": [i % 3 for i in range(rows)], "scene": ["table"] * rows, "hand": ["inspire"] * rows,
        "grasp_id": [i if i < rows // 2 else gen_schema.GRASP_ID_STRIDE + i for i in range(rows)],
        "object_pos_world_m": rng.normal(size=(rows, 3)).tolist(),
        "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "root_pos_world_m": rng.normal(size=(rows, 3)).tolist(),
        "root_quat_wxyz_world": rng.normal(size=(rows, 4)).tolist(),
        "joint_pos_rad": [rng.uniform(0, 1, w).astype(np.float32).tolist() for w in widths],
        "contact_ids": [[0, 1]] * rows,
        **{k: rng.uniform(0, 0.01, rows).tolist() for k in ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint",
                                                            "energy")},
        "round": [0 if i < rows // 2 else 1 for i in range(rows)],
        "source": ["seed" if i < rows // 2 else "generated" for i in range(rows)],
        "point_index": list(range(rows)), "frames": _trajectories(rng, rows).tolist(),
        "key_frame": [NUM_FRAMES // 2] * rows, "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * rows,
        "control_hz": [20.0] * rows, "lift_height_m": rng.uniform(0.4, 0.5, rows).tolist(),
        "num_contact_fingers": [3] * rows,
    }
    cols["lift_height_m"][0] = -0.0
    cols["demo_id"] = gen_schema.demo_ids(cols)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pydict(cols, schema=schema), path)


@pytest.fixture
def built(tmp_path):
    work = tmp_path / "work"
    dataset = work / "generate" / "inspire" / "round-1" / "dataset.parquet"
    _round_dataset(dataset, 40)
    index = work / "assets" / "objects.parquet"
    index.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"object_id": list(OBJECTS), "split": list(OBJECTS.values())}), index)
    config = {"seed": 0, "device": "cpu", "release": {"name": "storage", "version": "0.1.0"}}
    receipt = build_release("storage", "0.1.0", tmp_path / "releases", [dataset], [], index, 0.25, work, None,
                            config, {"inspire": "CC BY-NC-SA 4.0"}, tmp_path / "receipt.json", rows_per_group=16)
    expected, _ = lift_rows(dataset, OBJECTS)
    return Path(receipt["path"]), expected.sort_by("demo_id"), dataset, index


def _bits(col: pa.ChunkedArray | pa.Array) -> np.ndarray | list:
    """The leaf values of a column: floats as their bit patterns (NaN payloads, -0.0 compared)."""
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    if pa.types.is_floating(arr.type):
        values = arr.to_numpy(zero_copy_only=False)
        return values.view({2: np.uint16, 4: np.uint32, 8: np.uint64}[values.itemsize])
    return arr.to_pylist()


def _assert_bit_identical(got: pa.Table, expected: pa.Table) -> None:
    assert got.schema.names == expected.schema.names
    for name in expected.schema.names:
        assert got.schema.field(name).type == expected.schema.field(name).type, name
        g, e = _bits(got.column(name)), _bits(expected.column(name))
        if isinstance(e, np.ndarray):
            np.testing.assert_array_equal(g, e, err_msg=name)
        else:
            assert g == e, name


def test_every_column_reads_back_bit_identical(built):
    rel, expected, _, _ = built
    part = rel / "data" / "lift" / "inspire" / "part-00000.parquet"
    _assert_bit_identical(pq.read_table(part), expected)
    frames = _bits(expected.column(TRAJECTORY))  # the special values are in the files
    assert np.isin(np.array([0x80000000, 0x7FC00123, 0x7F800000], np.uint32), frames).all()
    _assert_bit_identical(load_release(rel, task="lift", hand="inspire").to_table(), expected)
    assert verify_release(rel) == []


def test_hugging_face_datasets_reads_the_encoded_files(built):
    datasets = pytest.importorskip("datasets")
    rel, expected, _, _ = built
    ds = datasets.load_dataset("parquet", data_files=str(rel / "data" / "lift" / "inspire" / "*.parquet"),
                               split="train")
    got = ds.data.table
    for name in ("demo_id", TRAJECTORY, "key_joint_pos_rad", "lift_height_m", "e_task", "object_quat_wxyz_world"):
        g, e = _bits(got.column(name)), _bits(expected.column(name))
        if isinstance(e, np.ndarray):
            np.testing.assert_array_equal(g, e, err_msg=name)
        else:
            assert g == e, name


def test_the_files_use_the_chosen_encodings_and_fixed_size_vectors(built):
    rel, expected, _, _ = built
    f = pq.ParquetFile(rel / "data" / "lift" / "inspire" / "part-00000.parquet")
    schema = f.schema_arrow
    assert schema.field("key_joint_pos_rad").type == pa.list_(pa.float32(), len(JOINTS))
    assert schema.field("key_joint_pos_rad").metadata[b"unit"] == b"rad"
    for field in schema:  # every vector of the release is fixed-size
        if pa.types.is_list(field.type) or pa.types.is_large_list(field.type):
            pytest.fail(f"{field.name} is a variable-size list")
    wanted = rel_schema.column_encodings(schema)
    dictionary = set(rel_schema.write_options(schema)["use_dictionary"])
    meta = f.metadata
    assert meta.num_row_groups == 3  # 40 rows, rows_per_group 16
    for g in range(meta.num_row_groups):
        for i in range(meta.num_columns):
            c = meta.row_group(g).column(i)
            assert c.compression == "ZSTD", c.path_in_schema
            if c.path_in_schema in dictionary:
                assert "RLE_DICTIONARY" in c.encodings, c.path_in_schema
            else:
                assert wanted[c.path_in_schema] in c.encodings and "RLE_DICTIONARY" not in c.encodings, \
                    (c.path_in_schema, c.encodings)
    assert schema.field(TRAJECTORY).type == pa.list_(pa.list_(pa.float32(), NUM_FRAMES), len(FRAMES))  # per DoF
    assert "trajectory" not in schema.names and schema.metadata[b"dexdata.format_version"] == b"2.0"
    assert wanted["trajectory_by_dof.list.element.list.element"] == "BYTE_STREAM_SPLIT"
    assert wanted["key_joint_pos_rad.list.element"] == "BYTE_STREAM_SPLIT"
    assert wanted["demo_id"] == "DELTA_BYTE_ARRAY" and "object_id" in dictionary


def test_page_checksums_catch_a_flipped_byte(built, tmp_path):
    rel, expected, _, _ = built
    part = rel / "data" / "lift" / "inspire" / "part-00000.parquet"
    meta = pq.ParquetFile(part).metadata
    chunk = meta.row_group(0).column(expected.schema.names.index(TRAJECTORY))
    raw = bytearray(part.read_bytes())
    raw[chunk.data_page_offset + chunk.total_compressed_size // 2] ^= 0x01
    broken = tmp_path / "broken.parquet"
    broken.write_bytes(bytes(raw))
    with pytest.raises(OSError, match="CRC checksum verification failed"):
        pq.ParquetFile(broken, page_checksum_verification=True).read()


def test_a_key_pose_of_the_wrong_width_names_the_file_and_row(tmp_path):
    dataset = tmp_path / "dataset.parquet"
    _round_dataset(dataset, 6, joint_widths=[3, 3, 2, 3, 3, 3])
    with pytest.raises(ReleaseError, match=r"dataset\.parquet: row \d's list<element: float> value is not 3 "):
        lift_rows(dataset, OBJECTS)


def test_write_options_cover_every_leaf_of_both_format_versions():
    for labelled in (False, True):
        schema = rel_schema.release_schema("h", JOINTS, FRAMES, NUM_FRAMES, labelled)
        options = rel_schema.write_options(schema)
        leaves = {p for f in schema for p, _ in rel_schema.leaf_paths(f)}
        assert set(options["column_encoding"]) | set(options["use_dictionary"]) == leaves
        assert not set(options["column_encoding"]) & set(options["use_dictionary"])
        assert options["write_page_checksum"] is True
        assert json.loads(schema.metadata[b"dexdata.joint_names"]) == {"h": JOINTS}


def _bench():
    bench = Path(__file__).resolve().parents[3] / "benchmarks" / "release.py"
    spec = importlib.util.spec_from_file_location("_bench_release", bench)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_storage_benchmark_measures_lossless_files_and_keeps_the_planner_shape(built, tmp_path):
    bench = _bench()
    rel, expected, _, _ = built
    (key, table), = bench.release_tables(rel).items()
    assert key == ("lift", "inspire")
    _assert_bit_identical(table, expected)
    syn = bench.synthetic(table, 300, np.random.default_rng(0))
    assert syn.num_rows == 300 and len(set(syn.column("demo_id").to_pylist())) == 300
    assert syn.schema == table.schema
    traj = trajectory_frames(syn)
    held = traj[:, NUM_FRAMES // 2:-1]  # the hold phase stays constant (its last frame: a -0.0 in row 0)
    assert (held == held[:, :1]).all() and len(np.unique(traj[:, -1, 6])) == 300
    fm = bench.frame_major(syn)  # format 1.x's layout, same values
    assert fm.schema.field("trajectory").type == pa.list_(pa.list_(pa.float32(), len(FRAMES)), NUM_FRAMES)
    np.testing.assert_array_equal(trajectory_frames(fm).view(np.uint32), traj.view(np.uint32))
    r = bench.measure(syn, tmp_path / "m")
    assert r["lossless"] and r["demos"] == 300 and r["after"] < r["before"] and r["frame_major"] < r["before"]
    assert r["raw_traj"] == NUM_FRAMES * len(FRAMES) * 4 and 0 < r["traj"] < r["after"]
    assert 0 < r["f16_err_m"] < 1e-2 and r["float16"] < r["after"]
    changed = syn.set_column(syn.schema.get_field_index("e_dis"), "e_dis",
                             pa.array(np.nextafter(syn.column("e_dis").to_numpy(), 1.0)))
    assert not bench._lossless(syn, changed) and bench._lossless(syn, syn)


def test_trajectory_frames_reads_rows_tables_and_datasets_alike(built):
    rel, _, dataset, _ = built
    want = np.asarray(pq.read_table(dataset).sort_by("demo_id").column("frames").to_pylist(), np.float32)
    data = load_release(rel, task="lift", hand="inspire")
    got = rel_schema.trajectory_frames(data)
    assert got.shape == (40, NUM_FRAMES, len(FRAMES)) and got.dtype == np.float32
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    row = data.to_table().slice(5, 1).to_pylist()[0]
    np.testing.assert_array_equal(rel_schema.trajectory_frames(row), got[5])
    with pytest.raises(ReleaseError, match="need one trajectory column"):
        rel_schema.trajectory_frames(data.to_table().drop_columns([TRAJECTORY]))
    with pytest.raises(ReleaseError, match="needs one trajectory column"):
        rel_schema.trajectory_frames({k: v for k, v in row.items() if k != TRAJECTORY})
    # the column holds one series of N_frames per DoF: frames are its transpose
    series = np.asarray(data.to_table().column(TRAJECTORY).to_pylist(), np.float32)
    assert series.shape == (40, len(FRAMES), NUM_FRAMES)
    np.testing.assert_array_equal(series.transpose(0, 2, 1).view(np.uint32), got.view(np.uint32))
    wrong = pa.table({TRAJECTORY: pa.array([[[1.0, 2.0]]], pa.list_(pa.list_(pa.float64(), 2), 1))})
    with pytest.raises(ReleaseError, match=r"trajectory_by_dof is .*double.*, not N_DOF x N_frames float32"):
        rel_schema.trajectory_frames(wrong)


def _as_format_1(rel: Path, out: Path) -> Path:
    """A copy of the release ``rel`` as format 1.0 wrote it: the trajectory frame-major (N_frames x
    N_DOF) as ``trajectory``, format_version 1.0 in the files, info.json and the manifest, every
    checksum rewritten (so it verifies)."""
    shutil.copytree(rel, out)
    manifest = json.loads((out / "meta" / "manifest.json").read_text())
    for part in sorted(out.glob("data/*/*/part-*.parquet")):
        t = pq.read_table(part)
        frames = trajectory_frames(t)  # (rows, N_frames, N_DOF)
        i = t.schema.get_field_index(TRAJECTORY)
        column = pa.FixedSizeListArray.from_arrays(pa.FixedSizeListArray.from_arrays(
            pa.array(frames.reshape(-1)), frames.shape[2]), frames.shape[1])
        t = t.set_column(i, pa.field("trajectory", column.type), column)
        t = t.replace_schema_metadata({**t.schema.metadata, b"dexdata.format_version": b"1.0"})
        pq.write_table(t, part, row_group_size=16, **rel_schema.write_options(t.schema))
        manifest["files_sha256"][part.relative_to(out).as_posix()] = sha256_file(part)
    info = json.loads((out / "meta" / "info.json").read_text())
    feature = info["features"].pop(TRAJECTORY)
    info["features"]["trajectory"] = {"dtype": "float32", "unit": feature["unit"], "per": {
        k: {"shape": v["shape"][::-1], "names": v["names"]} for k, v in feature["per"].items()}}
    info["format_version"] = manifest["format_version"] = "1.0"
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    manifest["files_sha256"]["meta/info.json"] = sha256_file(out / "meta" / "info.json")
    croissant = json.loads((out / "croissant.json").read_text())
    for obj in croissant["distribution"]:
        if obj["@type"] == "cr:FileObject":
            obj["sha256"] = manifest["files_sha256"][obj["contentUrl"]]
    (out / "croissant.json").write_text(json.dumps(croissant, indent=2, sort_keys=True) + "\n")
    manifest["files_sha256"]["croissant.json"] = sha256_file(out / "croissant.json")
    manifest["content_sha256"] = content_digest({k: v for k, v in manifest["files_sha256"].items()
                                                 if k not in ("README.md", "croissant.json", "report.html")})
    (out / "meta" / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    write_checksums(out)
    return out


def test_a_format_1_release_still_loads_with_the_same_frames(built, tmp_path, caplog):
    rel, expected, _, _ = built
    old = _as_format_1(rel, tmp_path / "old")
    part = old / "data" / "lift" / "inspire" / "part-00000.parquet"
    assert "trajectory" in pq.read_schema(part).names and TRAJECTORY not in pq.read_schema(part).names
    assert verify_release(old) == []  # format 1.0's columns are the release columns of a 1.0 release
    with caplog.at_level("WARNING", logger="dexdata.release.schema"):
        data = load_release(old, task="lift", hand="inspire")  # verified: the checksums hold
    assert caplog.text == ""  # 1.0 is read in full, no "newer" warning
    got = trajectory_frames(data)
    want = trajectory_frames(load_release(rel, task="lift", hand="inspire"))
    assert got.shape == (40, NUM_FRAMES, len(FRAMES))
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))  # bit for bit, NaN payloads too
    table = data.to_table()
    assert table.column("trajectory").type == pa.list_(pa.list_(pa.float32(), len(FRAMES)), NUM_FRAMES)
    np.testing.assert_array_equal(trajectory_frames(table.slice(7, 1).to_pylist()[0]), want[7])
    _assert_bit_identical(table.drop_columns(["trajectory"]), expected.drop_columns([TRAJECTORY]))
    # verify checks each file's columns against its format: a 2.x column in a 1.0 release is named
    info = json.loads((rel / "meta" / "info.json").read_text())
    assert info["format_version"] == "2.0"
    problems = verify_release(_retag(rel, tmp_path / "mislabelled", "1.0"))
    assert any("columns differ from the release schema (missing ['trajectory'], extra ['trajectory_by_dof'])" in p
               for p in problems), problems


def _retag(rel: Path, out: Path, version: str) -> Path:
    """A copy of ``rel`` whose info.json and manifest say format ``version`` (checksums rewritten)."""
    shutil.copytree(rel, out)
    manifest = json.loads((out / "meta" / "manifest.json").read_text())
    info = json.loads((out / "meta" / "info.json").read_text())
    info["format_version"] = manifest["format_version"] = version
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    manifest["files_sha256"]["meta/info.json"] = sha256_file(out / "meta" / "info.json")
    manifest["content_sha256"] = content_digest({k: v for k, v in manifest["files_sha256"].items()
                                                 if k not in ("README.md", "croissant.json", "report.html")})
    (out / "meta" / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    write_checksums(out)
    return out


def test_a_format_3_release_is_refused_by_name(built, tmp_path):
    rel, _, _, _ = built
    newer = _retag(rel, tmp_path / "newer", "3.0")
    info = newer / "meta" / "info.json"
    with pytest.raises(ReleaseError, match=rf"{info}: release format 3.0 is newer than this dexdata reads "
                                           r"\(1.x, 2.x, up to 2.1\): upgrade dexdata"):
        load_release(newer, task="lift", hand="inspire")
