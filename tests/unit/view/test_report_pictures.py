"""The release report's grasp pictures (dexdata.release.pictures) on a small real release."""

from __future__ import annotations

import base64
import io
import re
import shutil

import numpy as np
from PIL import Image

from _view_inputs import make_release
from dexdata.release.pictures import key_pose_grid


def _png(html: str) -> np.ndarray:
    section = html[html.index('id="pictures-section"'):]
    b64 = re.search(r'src="data:image/png;base64,([^"]+)"', section).group(1)
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))


def test_report_has_a_grid_of_key_poses(tmp_path, repo_root):
    built = make_release(tmp_path, repo_root)
    html = (built["release"] / "report.html").read_text()
    assert "3 key poses of 1 hand(s)" in html  # 3 successes (per_kind), no simulate/ folder: no failures
    img = _png(html)
    blue = (img[..., 2].astype(int) - img[..., 0] > 40).sum()  # the hand
    orange = (img[..., 0].astype(int) - img[..., 2] > 60).sum()  # the object
    assert blue > 1000 and orange > 1000, (blue, orange)


def test_grid_says_why_it_is_missing(tmp_path, repo_root):
    built = make_release(tmp_path, repo_root)
    b64, note = key_pose_grid(built["release"], None, ["inspire"])
    assert b64 is None and "work folder" in note
    shutil.rmtree(built["work"] / "assets" / "objects" / "proc-box-0000")
    b64, note = key_pose_grid(built["release"], built["work"], ["inspire"], per_kind=6)  # every row
    assert b64 is not None and note.endswith("left out, mesh missing: assets/objects/proc-box-0000/prepared/mesh.obj")
