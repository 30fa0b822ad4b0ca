"""The viewer in a real browser: headless Chromium (Debian package) opens the served page and the
static export, picks a demonstration, plays it; the page's state (#status) and a screenshot are checked."""

from __future__ import annotations

import functools
import shutil
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import quote

import numpy as np
import pytest
from PIL import Image

from _view_inputs import make_release
from dexdata.view.app import open_viewer
from dexdata.view.browser import dump_dom, find_chromium, page_status, screenshot
from dexdata.view.export import export_static
from dexdata.view.server import make_server

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(find_chromium() is None, reason="no chromium (environments/viewer.sh installs it)")]


@pytest.fixture(scope="module")
def built(tmp_path_factory, repo_root):
    return make_release(tmp_path_factory.mktemp("viewrel"), repo_root)


@pytest.fixture()
def served(built, tmp_path):
    work = tmp_path / "work"
    shutil.copytree(built["work"], work)
    viewer = open_viewer(built["release"], work=work, cache_dir=tmp_path / "cache")
    server = make_server(viewer, 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}", viewer, work
    server.shutdown()
    server.server_close()


def _not_blank(png, min_colours: int = 200) -> np.ndarray:
    img = np.asarray(Image.open(png).convert("RGB"))
    canvas = img[60:-40, 370:]  # the 3D view (right of the list, between the info line and the controls)
    colours = len(np.unique(canvas.reshape(-1, 3), axis=0))
    assert colours >= min_colours and canvas.std() > 10, f"{png}: looks blank ({colours} colours)"
    return canvas


def _hand_pixels(canvas: np.ndarray) -> int:
    """Pixels of the hand's blue (90, 140, 220) under lighting: blue clearly above red."""
    c = canvas.astype(int)
    return int(((c[..., 2] - c[..., 0] > 40) & (c[..., 2] > 80)).sum())


def test_served_page_plays_a_demonstration(served, tmp_path):
    base, viewer, _ = served
    state = page_status(dump_dom(f"{base}/?first=1&play=1", budget_ms=3000))
    assert state["errors"] == "" and state["state"] == "playing", state
    assert int(state["frames-played"]) >= 5 and state["demo"] == viewer.release.index.column("demo_id")[0].as_py()
    png = screenshot(f"{base}/?first=1&frame=0", tmp_path / "served.png", budget_ms=3000)
    assert _hand_pixels(_not_blank(png)) > 500


def test_filter_and_pick_by_id_at_any_frame(served):
    base, viewer, _ = served
    demo_id = viewer.release.index.column("demo_id")[-1].as_py()
    state = page_status(dump_dom(f"{base}/?demo={quote(demo_id)}&frame=20", budget_ms=2000))
    assert state["errors"] == "" and state["demo"] == demo_id and state["frame"] == "20", state


def test_page_shows_a_missing_mesh_and_a_bad_id(served):
    base, viewer, work = served
    demo_id = viewer.release.index.column("demo_id")[0].as_py()
    row = viewer.release.index.to_pylist()[0]
    mesh = work / "assets/objects" / row["object_id"] / "prepared/mesh.obj"
    mesh.unlink()
    state = page_status(dump_dom(f"{base}/?demo={quote(demo_id)}", budget_ms=2000))
    assert state["state"] == "error" and str(mesh) in state["message"], state
    state = page_status(dump_dom(f"{base}/?demo=lift/none", budget_ms=2000))
    assert state["state"] == "error" and "no demonstration 'lift/none'" in state["message"], state


def test_static_export_plays_the_same_way(built, tmp_path):
    viewer = open_viewer(built["release"], cache_dir=tmp_path / "cache")
    summary = export_static(viewer, tmp_path / "site", 3)
    assert summary["demos"] == 3 and (tmp_path / "site/mesh/hand/inspire.glb").is_file()
    handler = functools.partial(SimpleHTTPRequestHandler, directory=str(tmp_path / "site"))
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    try:
        state = page_status(dump_dom(f"{base}/index.html?first=1&play=1", budget_ms=3000))
        assert state["errors"] == "" and state["state"] == "playing" and int(state["frames-played"]) >= 5, state
        png = screenshot(f"{base}/index.html?first=1&frame=0", tmp_path / "static.png", budget_ms=3000)
        assert _hand_pixels(_not_blank(png)) > 500
    finally:
        server.shutdown()
        server.server_close()
