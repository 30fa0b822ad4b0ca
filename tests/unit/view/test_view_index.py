"""The viewer's index, scenes and server on a small real release (no browser)."""

from __future__ import annotations

import json
import shutil
import threading
import urllib.error
import urllib.request

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from _view_inputs import make_release
from dexdata.cli import main
from dexdata.errors import ReleaseError
from dexdata.view.app import open_viewer
from dexdata.view.index import list_demos, open_release, read_demo
from dexdata.release.schema import TRAJECTORY, trajectory_frames
from dexdata.view.scene import demo_scene, hand_frames, work_folder
from dexdata.view.server import make_server


@pytest.fixture(scope="module")
def built(tmp_path_factory, repo_root):
    return make_release(tmp_path_factory.mktemp("viewrel"), repo_root)


def test_index_is_built_once_then_read_from_the_cache(built, tmp_path):
    rel = open_release(built["release"], tmp_path)
    assert rel.num_demos == 6 and rel.index_path.is_file()
    assert rel.index.column("demo_id").to_pylist() == sorted(rel.index.column("demo_id").to_pylist())
    assert set(rel.index.column("row_group").to_pylist()) == {0, 1}  # rows_per_group 4: two groups
    # every index entry points at its own row
    for demo_id in rel.index.column("demo_id").to_pylist():
        assert read_demo(rel, demo_id)["row"]["demo_id"] == demo_id
    mtime = rel.index_path.stat().st_mtime_ns
    again = open_release(built["release"], tmp_path)
    assert again.index_path.stat().st_mtime_ns == mtime 
    for col in ("demo_id", "file", "row_group", "row"):
        assert again.index.column(col).to_pylist() == rel.index.column(col).to_pylist()


def test_filters_narrow_the_list(built, tmp_path):
    rel = open_release(built["release"], tmp_path)
    everything = list_demos(rel, {})
    assert everything["total"] == 6 and everything["choices"]["split"] == ["test", "train"]
    test_only = list_demos(rel, {"split": "test", "hand": "inspire"})
    assert 0 < test_only["total"] < 6 and {r["split"] for r in test_only["rows"]} == {"test"}
    assert list_demos(rel, {"object_id": "no-such-object"})["total"] == 0
    with pytest.raises(ValueError, match="unknown filter"):
        list_demos(rel, {"colour": "red"})


def test_scene_poses_follow_the_trajectory(built, tmp_path):
    viewer = open_viewer(built["release"], cache_dir=tmp_path)
    assert viewer.work == built["work"] == work_folder(built["release"], viewer.release.manifest)
    demo_id = viewer.release.index.column("demo_id")[0].as_py()
    s = viewer.scene(demo_id)
    demo = read_demo(viewer.release, demo_id)
    row = demo["row"]
    traj = trajectory_frames(row)  # (N_frames, N_DOF) from the joint-major column
    assert np.asarray(row[TRAJECTORY]).shape == (traj.shape[1], 24)  # stored one series per DoF
    hand = np.asarray(s["hand_poses"]).reshape(s["num_frames"], len(s["hand_links"]), 4, 4)
    assert s["num_frames"] == len(traj) == 24 and s["key_frame"] == 12
    # the scene's frames are trajectory_frames': forward kinematics of exactly those frames
    want = hand_frames(viewer.hand("inspire"), traj, row["base_quat_wxyz_world"])
    assert s["hand_poses"] == np.round(want.reshape(len(traj), -1), 6).tolist()
    # a format 1.x row (the same frames, frame-major ``trajectory``) gives the same scene
    old = {**{k: v for k, v in row.items() if k != TRAJECTORY}, "trajectory": traj.tolist()}
    assert demo_scene(old, demo["meta"], viewer.hand("inspire"), viewer.object("lift", row["object_id"])) == s
    root = s["hand_links"].index(viewer.hand("inspire").kinematics.link_names[0])
    # base frame is the identity: the root link's position is the trajectory's root x, y, z
    np.testing.assert_allclose(hand[:, root, :3, 3], traj[:, :3], atol=1e-5)
    # fingers move relative to the palm while they close
    tip = -1  # the last drawn link: a distal finger link
    rel_tip = np.linalg.inv(hand[:, root]) @ hand[:, tip]
    assert np.abs(rel_tip[0, :3, 3] - rel_tip[-1, :3, 3]).max() > 1e-3
    obj = np.asarray(s["object_poses"]).reshape(s["num_frames"], 1, 4, 4)[:, 0]
    np.testing.assert_allclose(obj[0, :3, 3], [0.0, 0.0, 0.04])
    np.testing.assert_allclose(obj[:12], obj[:1].repeat(12, 0))  # on the table until the key frame
    rise = obj[-1, 2, 3] - obj[12, 2, 3]
    np.testing.assert_allclose(rise, traj[-1, 2] - traj[12, 2], atol=1e-5)  # then held by the palm
    glb = trimesh.load(trimesh.util.wrap_as_stream(viewer.hand("inspire").glb), file_type="glb")
    assert set(s["hand_links"]) <= set(glb.geometry)


def test_server_answers_and_names_missing_files(built, tmp_path):
    release = tmp_path / "rel"
    shutil.copytree(built["release"], release)
    work = tmp_path / "work"
    shutil.copytree(built["work"], work)
    viewer = open_viewer(release, work=work, cache_dir=tmp_path / "cache")
    server = make_server(viewer, 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    try:
        demos = json.load(urllib.request.urlopen(f"{base}/api/demos?task=lift"))
        assert demos["total"] == 6
        demo = demos["rows"][0]
        scene = json.load(urllib.request.urlopen(f"{base}/api/demo?id={urllib.request.quote(demo['demo_id'])}"))
        assert scene["info"]["demo_id"] == demo["demo_id"]
        assert urllib.request.urlopen(f"{base}/mesh/hand/inspire.glb").read()[:4] == b"glTF"
        other = next(r for r in demos["rows"] if r["object_id"] != demo["object_id"])  # not loaded yet
        mesh = work / "assets/objects" / other["object_id"] / "prepared/mesh.obj"
        mesh.unlink()
        for url in (f"{base}/mesh/object/lift/{other['object_id']}.glb",
                    f"{base}/api/demo?id={urllib.request.quote(other['demo_id'])}"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(url)
            assert err.value.code == 500 and f"{mesh}: object {other['object_id']!r} mesh not found" in json.load(
                err.value)["error"]
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"{base}/api/demo?id=lift/nothing")
        assert err.value.code == 404 and "no demonstration" in json.load(err.value)["error"]
    finally:
        server.shutdown()
        server.server_close()


def test_bad_releases_are_refused_naming_the_file(built, tmp_path):
    with pytest.raises(ReleaseError, match="not a dexdata release"):
        open_release(tmp_path, tmp_path / "cache")
    release = tmp_path / "rel"
    shutil.copytree(built["release"], release)
    info = release / "meta/info.json"
    meta = json.loads(info.read_text())
    meta["format_version"] = "3.0"
    info.write_text(json.dumps(meta))
    with pytest.raises(ReleaseError, match=f"{info}: release format 3.0 is newer"):
        open_release(release, tmp_path / "cache")
    with pytest.raises(ReleaseError, match="work folder"):
        open_viewer(built["release"], work=tmp_path / "nowhere", cache_dir=tmp_path / "cache")


def test_a_stale_cached_index_is_rebuilt(built, tmp_path):
    rel = open_release(built["release"], tmp_path)
    pq.write_table(rel.index.slice(0, 2), rel.index_path)
    assert open_release(built["release"], tmp_path).num_demos == 6


def test_cli_names_the_bad_release_and_exits_1(built, tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 1
    assert f"error: {tmp_path}: not a dexdata release (no meta/manifest.json)" in capsys.readouterr().err
    release = tmp_path / "rel"
    shutil.copytree(built["release"], release)
    (release / "meta/info.json").write_text(json.dumps({**json.loads((release / "meta/info.json").read_text()),
                                                        "format_version": "one"}))
    assert main(["view", "--static", str(release), "--out", str(tmp_path / "site")]) == 1
    assert "format_version 'one' is not MAJOR.MINOR" in capsys.readouterr().err
