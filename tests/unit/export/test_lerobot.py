"""The LeRobot v3.0 export on a small real release written with the release schema: layout, frames
and indices, episode ranges, state/action values, tasks, info.json, stats against numpy (and the
quantile estimate against a plain transcription of LeRobot's histogram algorithm), the file roll-over,
byte-identical re-exports, overwrite refusal, errors for missing or broken releases, the CLI, and
loading the files the way LeRobot does (its features through Hugging Face ``datasets``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from dexdata.export import ExportError, export_lerobot
from dexdata.export import lerobot as lr
from dexdata.release import load_release, verify_release
from dexdata.release.checksums import write_checksums
from dexdata.release.stage import ReleaseError, content_digest, sha256_file
from dexdata.release.schema import FORMAT_VERSION, TRAJECTORY, release_schema, trajectory_frames

ROOT = ["x", "y", "z", "a", "b", "c"]
HANDS = {"shadow": ["ffj0", "ffj1", "ffj2", "thj0"], "inspire": ["index", "thumb", "pinky"]}
# (task, hand): (episodes, frames per episode, rows per part file)
GROUPS = {("lift", "shadow"): (5, 6, 3), ("articulation", "shadow"): (3, 4, 10), ("lift", "inspire"): (4, 6, 10)}
FPS = 25.0
LICENCES = {"shadow": "Apache-2.0 (MuJoCo Menagerie)", "inspire": "CC BY-NC-SA 4.0 (Inspire Robotics)"}


def _rows(task: str, hand: str, n: int, frames: int, rng: np.random.Generator) -> list[dict]:
    joints = HANDS[hand]
    rows = []
    for i in range(n):
        obj = f"proc-box-{i % 2:04d}" if task == "lift" else f"art-drawer-{i % 2}"
        rows.append({
            "demo_id": f"{task}/{hand}/{obj}/{0.08 if task == 'lift' else 1}/{i % 3 if task == 'lift' else -1}/{i:03d}",
            "task": task, "hand": hand, "object_id": obj, "object_scale_m": 0.08 if task == "lift" else 1.0,
            "pose_id": i % 3 if task == "lift" else -1,
            "articulation_joint": "" if task == "lift" else f"slider_{i % 2}",
            "split": "train" if i % 2 == 0 else "test", "round": i % 2, "source": "seed" if i % 2 == 0 else "generated",
            "key_frame": frames // 2,
            "trajectory": rng.normal(size=(frames, len(ROOT) + len(joints))).astype(np.float32).tolist(),
            "control_hz": FPS, "base_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0],
            "object_pos_world_m": rng.normal(size=3).tolist(), "object_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0],
            "key_root_pos_world_m": rng.normal(size=3).tolist(), "key_root_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0],
            "key_joint_pos_rad": rng.uniform(0, 1, len(joints)).astype(np.float32).tolist(),
            "e_task": 0.1, "e_dis": 0.01, "e_sdf": 0.0, "e_self": 0.0, "e_joint": 0.0,
            "lift_height_m": 0.2 if task == "lift" else float("nan"),
            "opening": float("nan") if task == "lift" else 0.3,
            "num_contact_fingers": 3,
        })
    return rows


def _engine_labels(rows: list[dict], task: str) -> list[dict]:
    """simulate.require [sapien, mujoco]: both engines' labels (format 2.1)."""
    nan = float("nan")
    for i, r in enumerate(rows):
        lift = task == "lift"
        r.update({"engines": ["sapien", "mujoco"], "engine_success": [True, True],
                  "engine_failure_reason": ["ok", "ok"],
                  "engine_object_displacement_world_m": [[0.0, 0.01, 0.2], [0.0, 0.0, 0.21 + i]] if lift
                  else [[nan] * 3] * 2,
                  "engine_object_displacement_m": [0.2, 0.21 + i] if lift else [nan] * 2,
                  "engine_lift_height_m": [0.2, 0.21 + i] if lift else [nan] * 2,
                  "engine_opening": [nan] * 2 if lift else [0.3, 0.28 + i]})
    return rows


def _format_1_schema(schema: pa.Schema) -> pa.Schema:
    """The release schema as format 1.x had it: the trajectory frame-major (N_frames x N_DOF) as
    ``trajectory``, in the place of today's ``trajectory_by_dof``."""
    i = schema.get_field_index(TRAJECTORY)
    num_dof, num_frames = schema.field(i).type.list_size, schema.field(i).type.value_type.list_size
    fmt = schema.metadata[b"dexdata.format_version"].decode().replace("2.", "1.", 1)
    old = pa.field("trajectory", pa.list_(pa.list_(pa.float32(), num_dof), num_frames))
    return schema.set(i, old).with_metadata({**schema.metadata, b"dexdata.format_version": fmt.encode()})


def write_release(root: Path, groups=GROUPS, seed: int = 0, engine_labels: bool = False,
                  frame_major: bool = False) -> Path:
    """A release folder as release/stage.py lays it out: sorted part files, info.json, manifest;
    ``frame_major``: as format 1.x wrote it (the same values, the trajectory N_frames x N_DOF)."""
    rng = np.random.default_rng(seed)
    rel = root / "tiny" / "0.0.1"
    files = {}
    for (task, hand), (n, frames, per_file) in sorted(groups.items()):
        schema = release_schema(hand, HANDS[hand], ROOT + HANDS[hand], frames, engine_labels)
        rows = _rows(task, hand, n, frames, rng)
        rows = _engine_labels(rows, task) if engine_labels else rows
        if frame_major:
            schema = _format_1_schema(schema)
        else:  # format 2.x: one series per DoF
            rows = [{**{k: v for k, v in r.items() if k != "trajectory"},
                     TRAJECTORY: np.asarray(r["trajectory"], np.float32).T.tolist()} for r in rows]
        table = pa.Table.from_pylist(rows, schema=schema).sort_by("demo_id")
        out = rel / "data" / task / hand
        out.mkdir(parents=True)
        for i, start in enumerate(range(0, table.num_rows, per_file)):
            p = out / f"part-{i:05d}.parquet"
            pq.write_table(table.slice(start, per_file), p, compression="zstd")
            files[p.relative_to(rel).as_posix()] = sha256_file(p)
    fmt = table.schema.metadata[b"dexdata.format_version"].decode()
    info = {"format_version": fmt, "name": "tiny", "version": "0.0.1", "fps": FPS,
            "counts": {"total": sum(g[0] for g in groups.values()),
                       "by_task_hand": {f"{t}/{h}": g[0] for (t, h), g in sorted(groups.items())}}, "features": {}}
    (rel / "meta").mkdir()
    (rel / "meta" / "info.json").write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    files["meta/info.json"] = sha256_file(rel / "meta" / "info.json")
    manifest = {"format_version": fmt, "name": "tiny", "version": "0.0.1",
                "content_sha256": content_digest(files), "files_sha256": files,
                "licences": {"data": "Apache-2.0", "hands": LICENCES},
                "citation": "@misc{tiny-0_0_1,\n  title = {{tiny}},\n  year = {2026}\n}"}
    (rel / "meta" / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    write_checksums(rel)
    return rel


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    return write_release(tmp_path_factory.mktemp("release"))


@pytest.fixture(scope="module")
def exported(release, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("export") / "lerobot"
    return out, export_lerobot(release, out)


def _data(ds: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(f) for f in sorted((ds / "data").glob("*/*.parquet"))])


def _episodes(ds: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(f) for f in sorted((ds / "meta" / "episodes").glob("*/*.parquet"))])


def _source(release: Path, hand: str) -> pd.DataFrame:
    """The hand's release rows sorted by demo_id (one load per task: frame counts may differ)."""
    parts = [load_release(release, task=t, hand=hand, as_pandas=True) for t in ("articulation", "lift")
             if (release / "data" / t / hand).is_dir()]
    return pd.concat(parts).sort_values("demo_id").reset_index(drop=True)


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------------------------------


def test_one_dataset_per_hand_with_the_v3_layout(exported):
    out, summary = exported
    assert sorted(p.name for p in out.iterdir()) == ["inspire", "shadow"]
    assert summary["codebase_version"] == "v3.0" and summary["skipped"] == []
    for hand in HANDS:
        ds = out / hand
        for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet", "meta/dexdata.json", "README.md",
                    "data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet"):
            assert (ds / rel).is_file(), (hand, rel)
        assert summary["datasets"][hand]["path"] == str(ds)
    assert not list(out.parent.glob(".lerobot.*")), "temporary folder left behind"
    assert oct((out / "shadow" / "meta" / "info.json").stat().st_mode & 0o777) == "0o644"


def test_info_json_fields_and_types(exported, release):
    out, summary = exported
    info = json.loads((out / "shadow" / "meta" / "info.json").read_text())
    n_ep = 5 + 3
    n_frames = 5 * 6 + 3 * 4
    assert list(info) == ["codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks",
                          "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits",
                          "data_path", "video_path", "features"]
    assert info["codebase_version"] == "v3.0" and info["robot_type"] == "shadow"
    assert (info["total_episodes"], info["total_frames"]) == (n_ep, n_frames)
    assert info["fps"] == 25 and isinstance(info["fps"], int)
    assert (info["chunks_size"], info["data_files_size_in_mb"], info["video_files_size_in_mb"]) == (1000, 100, 500)
    assert info["splits"] == {"train": f"0:{n_ep}"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None
    names = ROOT + HANDS["shadow"]
    meta_names = json.loads(pq.read_schema(sorted(release.glob("data/lift/shadow/*.parquet"))[0])
                            .metadata[b"dexdata.frame_names"])["shadow"]
    assert meta_names == names
    feats = info["features"]
    assert list(feats) == ["observation.state", "action", "timestamp", "frame_index", "episode_index", "index",
                           "task_index"]
    for key in ("observation.state", "action"):
        assert feats[key]["dtype"] == "float32" and feats[key]["shape"] == [len(names)] and feats[key]["names"] == names
    assert feats["timestamp"] == {"dtype": "float32", "shape": [1], "names": None, "fps": 25}
    for key in ("frame_index", "episode_index", "index", "task_index"):
        assert feats[key]["dtype"] == "int64" and feats[key]["shape"] == [1]
    assert not any("/" in k for k in feats)  # LeRobot's _validate_feature_names
    tasks = pd.read_parquet(out / "shadow" / "meta" / "tasks.parquet")
    assert info["total_tasks"] == len(tasks) == summary["datasets"]["shadow"]["tasks"]
    # the data files' columns are the features, typed as LeRobot's hf features make them
    schema = pq.read_schema(out / "shadow" / "data" / "chunk-000" / "file-000.parquet")
    assert schema.names == list(feats)
    for key, ft in feats.items():
        t = schema.field(key).type
        if ft["shape"] == [1]:
            assert t == getattr(pa, ft["dtype"])(), key
        else:
            assert pa.types.is_fixed_size_list(t) and t.list_size == ft["shape"][0] and t.value_type == pa.float32()


def test_frames_indices_and_episode_ranges(exported, release):
    out, _ = exported
    ds = out / "shadow"
    data, eps = _data(ds), _episodes(ds)
    src = _source(release, "shadow")
    assert eps.column("demo_id").to_pylist() == src["demo_id"].tolist()  # sorted by demo_id
    lengths = eps.column("length").to_pylist()
    assert lengths == [len(trajectory_frames(r)) for _, r in src.iterrows()]
    assert data.num_rows == sum(lengths) == json.loads((ds / "meta" / "info.json").read_text())["total_frames"]
    assert data.column("index").to_pylist() == list(range(data.num_rows))
    assert eps.column("episode_index").to_pylist() == list(range(len(src)))
    start = eps.column("dataset_from_index").to_pylist()
    stop = eps.column("dataset_to_index").to_pylist()
    assert start[0] == 0 and stop[-1] == data.num_rows and start[1:] == stop[:-1]
    assert [b - a for a, b in zip(start, stop)] == lengths
    ep_col = np.asarray(data.column("episode_index"))
    frame = np.asarray(data.column("frame_index"))
    ts = np.asarray(data.column("timestamp"))
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False))
    action = np.stack(data.column("action").to_numpy(zero_copy_only=False))
    for e, (a, b) in enumerate(zip(start, stop)):
        assert (ep_col[a:b] == e).all()
        assert frame[a:b].tolist() == list(range(b - a))
        np.testing.assert_array_equal(ts[a:b], (np.arange(b - a) / 25.0).astype(np.float32))
        assert np.allclose(np.diff(ts[a:b]), 1 / 25.0, rtol=0, atol=1e-4)  # LeRobot's tolerance_s sync check
        traj = trajectory_frames(src.iloc[e])  # (N_frames, N_DOF), the frames of trajectory_by_dof
        np.testing.assert_array_equal(state[a:b], traj)  # observation.state = frame t
        np.testing.assert_array_equal(action[a:b - 1], traj[1:])  # action = frame t + 1
        np.testing.assert_array_equal(action[b - 1], traj[-1])  # the last frame repeats
    assert ts.dtype == np.float32 and state.dtype == np.float32
    # the release's own columns per episode
    for col in ("object_id", "split", "articulation_joint", "source"):
        assert eps.column(col).to_pylist() == src[col].tolist(), col
    assert eps.column("round").to_pylist() == src["round"].tolist()


def test_tasks_table_and_task_index(exported, release):
    out, _ = exported
    ds = out / "shadow"
    tasks = pd.read_parquet(ds / "meta" / "tasks.parquet")
    assert tasks.index.name == "task" and tasks["task_index"].tolist() == list(range(len(tasks)))
    eps, data = _episodes(ds), _data(ds)
    src = _source(release, "shadow")
    expected = [f"lift the {o}" if t == "lift" else f"open the {j} of {o}"
                for t, o, j in zip(src["task"], src["object_id"], src["articulation_joint"])]
    assert [t[0] for t in eps.column("tasks").to_pylist()] == expected
    assert set(tasks.index) == set(expected)
    # task_index in first-appearance order, as LeRobot assigns it while recording
    assert list(tasks.index) == list(dict.fromkeys(expected))
    task_index = np.asarray(data.column("task_index"))
    for e, (a, b) in enumerate(zip(eps.column("dataset_from_index").to_pylist(),
                                   eps.column("dataset_to_index").to_pylist())):
        assert (task_index[a:b] == int(tasks.loc[expected[e]].task_index)).all()
    assert "open the slider_0 of art-drawer-0" in tasks.index and "lift the proc-box-0000" in tasks.index
    # a task-less dataset of the other hand has only lift tasks
    other = pd.read_parquet(out / "inspire" / "meta" / "tasks.parquet")
    assert all(t.startswith("lift the ") for t in other.index)


def _histogram_quantiles(x: np.ndarray, qs=lr.QUANTILES, bins=lr.QUANTILE_BINS) -> np.ndarray:
    """LeRobot's RunningQuantileStats for one batch, transcribed plainly (one dimension at a time)."""
    out = np.empty((len(qs), x.shape[1]))
    for d in range(x.shape[1]):
        v = x[:, d].astype(np.float64)
        edges = np.linspace(v.min() - 1e-10, v.max() + 1e-10, bins + 1)
        hist, _ = np.histogram(v, bins=edges)
        cum = np.cumsum(hist)
        for j, q in enumerate(qs):
            target = q * len(v)
            i = np.searchsorted(cum, target)
            if i == 0:
                out[j, d] = edges[0]
            elif i >= len(cum):
                out[j, d] = edges[-1]
            else:
                before, inside = cum[i - 1], cum[i] - cum[i - 1]
                step = edges[i + 1] - edges[i]
                out[j, d] = edges[i] if inside == 0 else edges[i] + (target - before) / inside * step
    return out


def test_episode_stats_quantiles_follow_lerobots_histogram_estimate():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(4, 64, 5)).astype(np.float32)
    x[1, :, 2] = 0.25  # a constant dimension
    x[2] = np.round(x[2], 1)  # repeated values
    st = lr.episode_stats(x)
    for e in range(x.shape[0]):
        ref = _histogram_quantiles(x[e])
        got = np.stack([st[k][e] for k in lr.STAT_KEYS[5:]])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(st["min"][e], x[e].min(axis=0))
        np.testing.assert_allclose(st["std"][e], x[e].astype(np.float64).std(axis=0), rtol=1e-12)
    assert st["count"].tolist() == [[64]] * 4
    one = lr.episode_stats(x[:, :1])  # one frame: quantiles are the mean, as LeRobot's basic stats
    np.testing.assert_array_equal(one["q50"], one["mean"])


def test_stats_match_numpy(exported):
    out, _ = exported
    ds = out / "shadow"
    data, eps = _data(ds), _episodes(ds)
    stats = json.loads((ds / "meta" / "stats.json").read_text())
    info = json.loads((ds / "meta" / "info.json").read_text())
    assert list(stats) == list(info["features"])
    for key in info["features"]:
        col = data.column(key)
        x = (np.stack(col.to_numpy(zero_copy_only=False)) if pa.types.is_fixed_size_list(col.type)
             else np.asarray(col)[:, None])
        st = {k: np.asarray(v) for k, v in stats[key].items()}
        assert list(stats[key]) == list(lr.STAT_KEYS)
        assert st["count"].tolist() == [data.num_rows]  # LeRobot: count has shape (1,)
        np.testing.assert_array_equal(st["min"], x.min(axis=0))
        np.testing.assert_array_equal(st["max"], x.max(axis=0))
        np.testing.assert_allclose(st["mean"], x.astype(np.float64).mean(axis=0), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(st["std"], x.astype(np.float64).std(axis=0), rtol=1e-9, atol=1e-12)
        for q in lr.STAT_KEYS[5:]:
            assert st[q].shape == st["mean"].shape
            assert (st[q] >= st["min"] - 1e-9).all() and (st[q] <= st["max"] + 1e-9).all()
        assert (st["q01"] <= st["q50"] + 1e-12).all() and (st["q50"] <= st["q99"] + 1e-12).all()
        # per-episode stats columns of the episodes table (stats/<feature>/<stat>), as LeRobot stores them
        for e, (a, b) in enumerate(zip(eps.column("dataset_from_index").to_pylist(),
                                       eps.column("dataset_to_index").to_pylist())):
            np.testing.assert_array_equal(eps.column(f"stats/{key}/min")[e].as_py(), x[a:b].min(axis=0))
            np.testing.assert_allclose(eps.column(f"stats/{key}/mean")[e].as_py(),
                                       x[a:b].astype(np.float64).mean(axis=0), rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(eps.column(f"stats/{key}/q50")[e].as_py(), _histogram_quantiles(x[a:b])[2],
                                       rtol=0, atol=1e-9)
            assert eps.column(f"stats/{key}/count")[e].as_py() == [b - a]
    # the episodes table's types: lists of float64, int64 min/max of the integer features, int64 counts
    schema = eps.schema
    assert schema.field("stats/observation.state/min").type == pa.list_(pa.float64())
    assert schema.field("stats/index/min").type == pa.list_(pa.int64())
    assert schema.field("stats/index/mean").type == pa.list_(pa.float64())
    assert schema.field("stats/action/count").type == pa.list_(pa.int64())
    assert schema.field("tasks").type == pa.list_(pa.string())
    for name in ("episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                 "dataset_to_index", "meta/episodes/chunk_index", "meta/episodes/file_index"):
        assert schema.field(name).type == pa.int64(), name


def test_second_export_is_byte_identical(exported, release, tmp_path):
    out, _ = exported
    again = tmp_path / "again"
    export_lerobot(release, again)
    a, b = _tree(out), _tree(again)
    assert sorted(a) == sorted(b)
    assert [k for k in a if a[k] != b[k]] == []


def test_refuses_to_overwrite_unless_asked(release, tmp_path):
    out = tmp_path / "ds"
    export_lerobot(release, out, hand="inspire")
    before = _tree(out)
    with pytest.raises(ExportError, match="not empty.*--overwrite"):
        export_lerobot(release, out, hand="inspire")
    assert _tree(out) == before
    (out / "stale.txt").write_text("from an older export")
    summary = export_lerobot(release, out, hand="inspire", overwrite=True)
    assert not (out / "stale.txt").exists() and summary["datasets"]["inspire"]["episodes"] == 4
    assert not list(tmp_path.glob(".ds.*")), "temporary or old folder left behind"
    # --overwrite never replaces a folder that is not an export
    other = tmp_path / "home"
    (other / "notes").mkdir(parents=True)
    (other / "notes" / "keep.txt").write_text("precious")
    with pytest.raises(ExportError, match="does not hold a LeRobot export"):
        export_lerobot(release, other, overwrite=True)
    assert (other / "notes" / "keep.txt").read_text() == "precious"
    # ... nor a folder of releases, nor a release (both have meta/info.json, as a LeRobot dataset does)
    releases = tmp_path / "releases" / "other"
    shutil.copytree(release, releases / "0.1.0")
    for target in (releases, releases / "0.1.0"):
        with pytest.raises(ExportError, match="does not hold a LeRobot export"):
            export_lerobot(release, target, hand="inspire", overwrite=True)
    assert verify_release(releases / "0.1.0") == []
    # an existing empty folder is fine; the release itself never is an output
    (tmp_path / "empty").mkdir()
    export_lerobot(release, tmp_path / "empty", hand="shadow")
    with pytest.raises(ExportError, match="outside the release"):
        export_lerobot(release, release / "lerobot")


def test_one_hand_into_out_itself(release, tmp_path):
    out = tmp_path / "inspire-lerobot"
    summary = export_lerobot(release, out, hand="inspire")
    assert list(summary["datasets"]) == ["inspire"] and summary["datasets"]["inspire"]["path"] == str(out)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["robot_type"] == "inspire" and info["total_episodes"] == 4 and info["total_frames"] == 24
    assert info["features"]["observation.state"]["shape"] == [len(ROOT) + 3]
    prov = json.loads((out / "meta" / "dexdata.json").read_text())
    manifest = json.loads((release / "meta" / "manifest.json").read_text())
    assert prov["release"] == {"name": "tiny", "version": "0.0.1", "format_version": FORMAT_VERSION,
                               "content_sha256": manifest["content_sha256"]}
    assert prov["episodes_by_task"] == {"lift": 4} and "t + 1" in prov["action"]
    with pytest.raises(ReleaseError, match="no data files for hand allegro.*inspire.*shadow"):
        export_lerobot(release, tmp_path / "x", hand="allegro")
    lift_only = export_lerobot(release, tmp_path / "lift", hand="shadow", tasks=["lift"])
    assert lift_only["datasets"]["shadow"]["episodes"] == 5
    with pytest.raises(ExportError, match="choose from"):
        export_lerobot(release, tmp_path / "y", tasks=["grasp"])


def test_files_roll_over_at_the_size_limit(release, tmp_path):
    out = tmp_path / "small"
    # ~1.2 kB per 6-frame episode: a 0.002 MB limit holds one episode per file; 2 files per chunk
    export_lerobot(release, out, hand="shadow", data_files_size_in_mb=0.002, chunks_size=2)
    info = json.loads((out / "meta" / "info.json").read_text())
    eps = _episodes(out)
    locs = list(zip(eps.column("data/chunk_index").to_pylist(), eps.column("data/file_index").to_pylist()))
    assert len(set(locs)) > 2 and max(c for c, _ in locs) >= 1 and max(f for _, f in locs) == 1
    assert locs == sorted(locs)
    for e, (chunk, file) in enumerate(locs):  # LeRobot's lookup: episode -> data_path -> rows of the episode
        path = out / info["data_path"].format(chunk_index=chunk, file_index=file)
        t = pq.read_table(path)
        rows = np.asarray(t.column("episode_index")) == e
        idx = np.asarray(t.column("index"))[rows]
        assert idx.tolist() == list(range(eps.column("dataset_from_index")[e].as_py(),
                                          eps.column("dataset_to_index")[e].as_py()))
    for f in sorted((out / "data").glob("*/*.parquet")):  # one row group per episode, as LeRobot writes
        pf = pq.ParquetFile(f)
        assert pf.num_row_groups == len(set(pf.read(columns=["episode_index"]).column(0).to_pylist()))
    assert _data(out).column("index").to_pylist() == list(range(info["total_frames"]))


def test_missing_or_broken_release_is_a_clear_error(release, tmp_path):
    with pytest.raises(ReleaseError, match=r"nope: no such release folder"):
        export_lerobot(tmp_path / "nope", tmp_path / "out")
    bare = tmp_path / "bare"
    (bare / "meta").mkdir(parents=True)
    with pytest.raises(ReleaseError, match=r"bare: not a dexdata release \(no meta/info.json\)"):
        export_lerobot(bare, tmp_path / "out")
    (bare / "meta" / "info.json").write_text("{not json")
    with pytest.raises(ReleaseError, match=r"info.json: not valid JSON"):
        export_lerobot(bare, tmp_path / "out")
    # a flipped byte in a data file: the release does not verify, naming the file
    broken = write_release(tmp_path / "broken")
    part = sorted(broken.glob("data/lift/shadow/*.parquet"))[0]
    raw = bytearray(part.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    part.write_bytes(bytes(raw))
    with pytest.raises(ReleaseError, match=rf"does not verify: {part}: sha256 differs"):
        export_lerobot(broken, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.*"))
    # without verification, a file that is not Parquet is named
    part.write_bytes(b"PAR1 truncated")
    with pytest.raises(ReleaseError, match=rf"{part}: not a readable Parquet file"):
        export_lerobot(broken, tmp_path / "out", verify=False)
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.*"))


def test_cli_export_lerobot(release, tmp_path, capsys):
    from dexdata.cli import main

    out = tmp_path / "cli"
    assert main(["export", "lerobot", str(release), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"{out / 'shadow'}: LeRobot v3.0 dataset of shadow, 8 episodes, 42 frames" in printed
    assert (out / "inspire" / "meta" / "info.json").is_file()
    assert main(["export", "lerobot", str(release), "--out", str(out)]) == 1
    assert "--overwrite" in capsys.readouterr().err
    assert main(["export", "lerobot", str(release), "--out", str(out), "--hand", "shadow", "--overwrite"]) == 0
    assert json.loads((out / "meta" / "info.json").read_text())["robot_type"] == "shadow"
    assert main(["export", "lerobot", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 1
    assert "missing: no such release folder" in capsys.readouterr().err


def test_loads_as_lerobot_loads_it(exported):
    """LeRobot's loading path without LeRobot (it pulls a CUDA torch): the hf features it derives from
    info.json applied to the data files, the episodes table without its stats columns, the tasks."""
    datasets = pytest.importorskip("datasets")
    out, _ = exported
    ds = out / "shadow"
    info = json.loads((ds / "meta" / "info.json").read_text())
    seq = getattr(datasets, "List", None)
    feats = {}
    for key, ft in info["features"].items():  # get_hf_features_from_features
        if tuple(ft["shape"]) == (1,):
            feats[key] = datasets.Value(dtype=ft["dtype"])
        elif seq is not None:
            feats[key] = seq(datasets.Value(dtype=ft["dtype"]), length=ft["shape"][0])
        else:
            feats[key] = datasets.Sequence(length=ft["shape"][0], feature=datasets.Value(dtype=ft["dtype"]))
    files = [str(p) for p in sorted((ds / "data").glob("*/*.parquet"))]
    hf = datasets.Dataset.from_parquet(files, features=datasets.Features(feats), cache_dir=str(out.parent / "hf"))
    assert len(hf) == info["total_frames"]
    row = hf[7]
    assert len(row["observation.state"]) == len(ROOT) + len(HANDS["shadow"]) and row["index"] == 7
    eps = datasets.Dataset.from_parquet([str(p) for p in sorted((ds / "meta" / "episodes").glob("*/*.parquet"))],
                                        cache_dir=str(out.parent / "hf"))
    eps = eps.select_columns([k for k in eps.features if not k.startswith("stats/")])
    assert len(eps) == info["total_episodes"] and eps[0]["dataset_from_index"] == 0
    assert eps[1]["dataset_from_index"] == eps[0]["dataset_to_index"]
    test_eps = [e["episode_index"] for e in eps if e["split"] == "test"]  # filter_episodes on a release column
    assert 0 < len(test_eps) < len(eps)
    tasks = pd.read_parquet(ds / "meta" / "tasks.parquet")
    assert eps[0]["tasks"][0] in tasks.index


def test_engine_labels_are_episode_columns(release, tmp_path):
    """A release with cross-engine labels (format 2.1): every engine's verdict and displacement are
    columns of meta/episodes/, after the release columns; the frames are those of a 2.0 release."""
    labelled = write_release(tmp_path / "labelled", engine_labels=True)
    assert not verify_release(labelled)
    export_lerobot(labelled, tmp_path / "out")
    ds = tmp_path / "out" / "shadow"
    ep = _episodes(ds)
    names = [n for n, _ in lr.ENGINE_EXTRAS]
    assert ep.column_names[-len(names):] == names
    src = _source(labelled, "shadow")
    assert ep.column("demo_id").to_pylist() == list(src["demo_id"])
    assert ep.column("engine_lift_height_m").to_pylist()[-1] == list(src["engine_lift_height_m"].iloc[-1])
    assert ep.column("engine_opening").to_pylist()[0] == [0.3, 0.28]  # articulation episodes first
    plain = tmp_path / "plain"
    export_lerobot(release, plain)
    assert _data(plain / "shadow").equals(_data(ds))
    assert not set(names) & set(_episodes(plain / "shadow").column_names)


def test_cards_carry_the_hands_licence_and_the_release_citation(exported, release, tmp_path):
    out, _ = exported
    manifest = json.loads((release / "meta" / "manifest.json").read_text())
    for hand, hf in (("shadow", "apache-2.0"), ("inspire", "cc-by-nc-sa-4.0")):
        text = (out / hand / "README.md").read_text()
        front = yaml.safe_load(text.split("---\n")[1])
        assert front["license"] == hf, hand
        assert LICENCES[hand] in text[text.index("## Licence"):] and manifest["citation"] in text
        info = front["dataset_info"][0]
        assert info["citation"] == manifest["citation"] and LICENCES[hand] in info["license"]
    datasets = pytest.importorskip("datasets")
    ds = datasets.load_dataset(str(out / "inspire"), split="train", cache_dir=str(tmp_path / "hf-cache"))
    assert "non-commercial" in ds.info.license and ds.info.citation == manifest["citation"]
    assert ds.info.description.startswith("LeRobot dataset (v3.0) of hand inspire")


def test_a_format_1_release_exports_the_same_frames(release, exported, tmp_path):
    """A release of format 1.x (the trajectory frame-major, ``trajectory``) still exports: the same
    rows written frame-major give byte-identical data and episodes files (the frames are read
    through trajectory_frames, whichever the layout)."""
    old = write_release(tmp_path / "old", frame_major=True)
    assert json.loads((old / "meta" / "info.json").read_text())["format_version"] == "1.0"
    assert "trajectory" in pq.read_schema(next(old.glob("data/lift/shadow/*.parquet"))).names
    assert not verify_release(old)
    for hand in HANDS:
        np.testing.assert_array_equal(trajectory_frames(load_release(old, task="lift", hand=hand)),
                                      trajectory_frames(load_release(release, task="lift", hand=hand)))
    export_lerobot(old, tmp_path / "out")
    out, _ = exported
    for hand in HANDS:
        for sub in ("data", "meta/episodes"):
            new_files = sorted((out / hand / sub).rglob("*.parquet"))
            old_files = sorted((tmp_path / "out" / hand / sub).rglob("*.parquet"))
            assert [f.relative_to(out) for f in new_files] == [f.relative_to(tmp_path / "out") for f in old_files]
            assert new_files and all(a.read_bytes() == b.read_bytes() for a, b in zip(new_files, old_files)), sub


def test_a_newer_release_format_is_refused(tmp_path):
    rel = write_release(tmp_path / "newer")
    info = rel / "meta" / "info.json"
    doc = json.loads(info.read_text())
    doc["format_version"] = "3.0"
    info.write_text(json.dumps(doc))
    with pytest.raises(ReleaseError, match=rf"{info}: release format 3.0 is newer than this dexdata reads"):
        export_lerobot(rel, tmp_path / "out", verify=False)
