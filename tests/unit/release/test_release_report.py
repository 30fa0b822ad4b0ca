"""report.html of a release (dexdata.release.report) on small synthetic releases."""

from __future__ import annotations

import base64
import io
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dexdata.release.stage import ReleaseError
from dexdata.release.report import previous_release, write_report
from dexdata.release.schema import release_schema

JOINTS = {"alpha": ["a0", "a1"], "beta": ["b0", "b1", "b2"], "gamma": ["g0"]}
NUM_FRAMES = 2
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ODD_OBJECT = "obj-b&<x>"


def _row(task: str, hand: str, obj: str, rnd: int, grasp: int, q: list[float], split: str = "train") -> dict:
    frame_width = 6 + len(JOINTS[hand])
    return {
        "demo_id": f"{task}/{hand}/{obj}/1/0/{grasp}", "task": task, "hand": hand, "object_id": obj,
        "object_scale_m": 1.0, "pose_id": 0, "articulation_joint": "" if task == "lift" else "hinge",
        "split": split, "round": rnd, "source": "seed" if rnd == 0 else "generated", "key_frame": 1,
        "trajectory_by_dof": [[0.0] * NUM_FRAMES for _ in range(frame_width)], "control_hz": 25.0,
        "base_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0], "object_pos_world_m": [0.0, 0.0, 0.0],
        "object_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0], "key_root_pos_world_m": [0.0, 0.0, 0.1],
        "key_root_quat_wxyz_world": [1.0, 0.0, 0.0, 0.0], "key_joint_pos_rad": q, "e_task": 0.1,
        "e_dis": 0.0, "e_sdf": 0.0, "e_self": 0.0, "e_joint": 0.0,
        "lift_height_m": 0.1 if task == "lift" else float("nan"),
        "opening": float("nan") if task == "lift" else 0.5, "num_contact_fingers": 3,
    }


def _write_release(folder: Path, rows: list[dict], empty: tuple[tuple[str, str], ...] = (),
                   version: str | None = None) -> dict:
    """data/<task>/<hand>/part-00000.parquet per (task, hand) of ``rows`` (plus 0-row files for
    ``empty``); meta/info.json when ``version`` is given. Returns the info dict."""
    groups: dict[tuple[str, str], list[dict]] = {key: [] for key in empty}
    for r in rows:
        groups.setdefault((r["task"], r["hand"]), []).append(r)
    for (task, hand), rs in sorted(groups.items()):
        names = JOINTS[hand]
        schema = release_schema(hand, names, ["x", "y", "z", "a", "b", "c", *names], NUM_FRAMES)
        table = pa.Table.from_pylist(sorted(rs, key=lambda r: r["demo_id"]), schema=schema)
        out = folder / "data" / task / hand
        out.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, out / "part-00000.parquet", compression="zstd")
    info = {"name": "synthetic", "version": version or "0.2.0", "format_version": "2.0", "fps": 25.0,
            "counts": {"by_task_hand": {f"{t}/{h}": len(rs) for (t, h), rs in sorted(groups.items())}}}
    if version is not None:
        (folder / "meta").mkdir(parents=True, exist_ok=True)
        (folder / "meta" / "info.json").write_text(json.dumps(info, sort_keys=True))
    return info


def _previous_rows() -> list[dict]:
    return [
        _row("lift", "alpha", "obj-a", 0, 0, [0.0, 0.0]),
        _row("lift", "alpha", "obj-a", 0, 1, [1.0, 1.0]),
        _row("lift", "beta", "obj-a", 0, 0, [0.0, 0.1, 0.2]),
        _row("lift", "beta", ODD_OBJECT, 0, 1, [0.3, 0.4, 0.5], split="test"),
    ]


def _current_rows() -> list[dict]:
    """The previous rows but beta's grasp 1, plus new rows: alpha [0.5, 0] (round 1), beta round 1,
    and an articulation task of alpha that the previous release lacks."""
    prev = _previous_rows()
    return [
        prev[0], prev[1], prev[2],
        _row("lift", "alpha", ODD_OBJECT, 1, 1_000_000, [0.5, 0.0], split="test"),
        _row("lift", "beta", "obj-a", 1, 1_000_000, [0.1, 0.1, 0.1]),
        _row("lift", "beta", "obj-a", 1, 1_000_001, [0.2, 0.2, 0.2]),
        _row("articulation", "alpha", "obj-a", 0, 0, [0.2, 0.3]),
    ]


ROUNDS = [
    {"hand": h, "round": r, "size": s, "new": n, "proposals": p, "proposals_kept": k, "rollouts": ro,
     "success_rate": sr, "h_mean": 1.0 + r, "h_std": 0.1, "h_mean_100": 0.5 + r, "h_std_100": 0.05}
    for h, r, s, n, p, k, ro, sr in [("beta", 1, 4, 2, 10, 4, 4, 0.5), ("alpha", 0, 2, 2, 0, 0, 3, 2 / 3),
                                     ("alpha", 1, 3, 1, 8, 2, 2, 0.5), ("beta", 0, 2, 2, 0, 0, 4, 0.5)]
]


class _Tables(HTMLParser):
    """Cell texts of every ``<table id=...>``, and every ``<img src>``."""

    def __init__(self, text: str):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.images: list[str] = []
        self._table: str | None = None
        self._cell: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._table = a.get("id")
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(a["src"])

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag in ("td", "th") and self._cell is not None:
            self.tables[self._table][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _dicts(table: list[list[str]]) -> list[dict[str, str]]:
    header, *rows = table
    return [dict(zip(header, r)) for r in rows]


@pytest.fixture
def releases(tmp_path: Path) -> dict:
    root = tmp_path / "releases" / "synthetic"
    _write_release(root / "0.1.0", _previous_rows(), version="0.1.0")
    cur = tmp_path / "releases" / "synthetic" / ".0.2.0.abcd.tmp"  # not yet renamed: no meta/
    info = _write_release(cur, _current_rows())
    return {"root": tmp_path / "releases", "previous": root / "0.1.0", "current": cur, "info": info}


def test_counts_tables(releases, tmp_path):
    out = tmp_path / "report.html"
    summary = write_report(releases["current"], out, releases["info"], ROUNDS, None)
    text = out.read_text()
    t = _Tables(text)
    counts = {(r["task"], r["hand"]): r for r in _dicts(t.tables["counts"])}
    assert set(counts) == {("articulation", "alpha"), ("lift", "alpha"), ("lift", "beta"), ("all", "")}
    assert [counts[("lift", "alpha")][k] for k in ("demonstrations", "train", "test", "round 0", "round 1")] == \
        ["3", "2", "1", "2", "1"]
    assert [counts[("lift", "beta")][k] for k in ("demonstrations", "train", "test", "round 0", "round 1")] == \
        ["3", "3", "0", "1", "2"]
    assert counts[("all", "")]["demonstrations"] == "7"
    long = {(r["task"], r["hand"], r["split"], r["round"]): r["demonstrations"]
            for r in _dicts(t.tables["counts-split-round"])}
    assert long == {("articulation", "alpha", "train", "0"): "1", ("lift", "alpha", "test", "1"): "1",
                    ("lift", "alpha", "train", "0"): "2", ("lift", "beta", "train", "0"): "1",
                    ("lift", "beta", "train", "1"): "2"}
    alpha = {(r["object"], r["task"]): r for r in _dicts(t.tables["objects-alpha"])}
    assert set(alpha) == {("obj-a", "articulation"), ("obj-a", "lift"), (ODD_OBJECT, "lift")}
    assert [alpha[("obj-a", "lift")][k] for k in ("round 0", "round 1", "total")] == ["2", "0", "2"]
    assert [alpha[(ODD_OBJECT, "lift")][k] for k in ("split", "round 0", "round 1", "total")] == \
        ["test", "0", "1", "1"]
    beta = {r["object"]: r for r in _dicts(t.tables["objects-beta"])}
    assert [beta["obj-a"][k] for k in ("round 0", "round 1", "total")] == ["1", "2", "3"]
    assert summary["total"] == 7 and summary["by_task_hand"] == {"articulation/alpha": 1, "lift/alpha": 3,
                                                                 "lift/beta": 3}
    assert summary["previous_version"] is None and summary["diversity"] is None
    assert 'id="no-previous"' in text


def test_rounds_and_figures(releases, tmp_path):
    from PIL import Image

    out = tmp_path / "report.html"
    summary = write_report(releases["current"], out, releases["info"], ROUNDS, None)
    text = out.read_text()
    t = _Tables(text)
    rounds = _dicts(t.tables["rounds"])
    assert [(r["hand"], r["round"]) for r in rounds] == [("alpha", "0"), ("alpha", "1"), ("beta", "0"), ("beta", "1")]
    assert float(rounds[0]["success_rate"]) == pytest.approx(2 / 3, abs=1e-4)
    assert rounds[3]["proposals_kept"] == "4"
    # rounds + entropy figures, one joint-histogram figure per hand
    assert summary["figures"] == 4 == len(t.images)
    for src in t.images:
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert png.startswith(PNG_SIGNATURE) and b"Software" not in png
        with Image.open(io.BytesIO(png)) as im:
            im.verify()
    assert "<script" not in text.lower() and "http://" not in text and "https://" not in text
    assert re.search(r'<h1 id="title">synthetic <span id="version">0\.2\.0</span></h1>', text)


def test_escapes_strings(releases, tmp_path):
    out = tmp_path / "report.html"
    write_report(releases["current"], out, {**releases["info"], "name": "a<b>&c"}, ROUNDS, None)
    text = out.read_text()
    assert "obj-b&amp;&lt;x&gt;" in text and "<x>" not in text
    assert "a&lt;b&gt;&amp;c" in text and "a<b>" not in text


def test_diversity_against_previous(releases, tmp_path):
    out = tmp_path / "report.html"
    summary = write_report(releases["current"], out, releases["info"], ROUNDS, releases["previous"])
    text = out.read_text()
    assert 'id="no-previous"' not in text and '<span id="previous-version">0.1.0</span>' in text
    rows = {(r["task"], r["hand"]): r for r in _dicts(_Tables(text).tables["diversity"])}
    assert set(rows) == {("articulation", "alpha"), ("lift", "alpha"), ("lift", "beta")}

    # lift/alpha: previous [0, 0], [1, 1]; new [0.5, 0]; common range [0, 1] per joint, 100 bins
    a = rows[("lift", "alpha")]
    assert [a[k] for k in ("before", "after", "new", "removed", "joints")] == ["2", "3", "1", "0", "2"]
    h_before = math.log(2)                                      # two values in two bins, both joints
    h_after = (math.log(3) - (2 / 3 * math.log(2 / 3) + 1 / 3 * math.log(1 / 3))) / 2
    assert float(a["H before"]) == pytest.approx(h_before, abs=1e-4)
    assert float(a["H after"]) == pytest.approx(h_after, abs=1e-4)
    assert float(a["ΔH"]) == pytest.approx(h_after - h_before, abs=1e-4)
    assert float(a["NN new→previous [rad]"]) == pytest.approx(0.5, abs=1e-4)          # to [0, 0]
    assert float(a["NN within previous [rad]"]) == pytest.approx(math.sqrt(2), abs=1e-4)
    d = summary["diversity"]["lift/alpha"]
    assert d["h_mean_before"] == pytest.approx(h_before) and d["h_mean_after"] == pytest.approx(h_after)
    assert d["nn_new_to_previous_rad"] == pytest.approx(0.5) and d["nn_within_previous_rad"] == pytest.approx(
        math.sqrt(2))

    # lift/beta: grasp 1 removed, two new poses
    b = summary["diversity"]["lift/beta"]
    assert (b["before"], b["after"], b["new"], b["removed"]) == (2, 3, 2, 1)
    # nearest previous pose of [0.1]*3 and [0.2]*3 is [0, 0.1, 0.2]
    nn = (math.sqrt(0.1 ** 2 + 0.1 ** 2) + math.sqrt(0.2 ** 2 + 0.1 ** 2)) / 2
    assert b["nn_new_to_previous_rad"] == pytest.approx(nn, abs=1e-6)
    assert b["nn_within_previous_rad"] == pytest.approx(math.sqrt(3 * 0.3 ** 2), abs=1e-6)

    # articulation/alpha: not in the previous release, only "after" is defined
    c = rows[("articulation", "alpha")]
    assert [c[k] for k in ("before", "after", "new", "H before", "NN new→previous [rad]")] == \
        ["0", "1", "1", "—", "—"]
    assert summary["diversity"]["articulation/alpha"]["h_mean_after"] == 0.0


def test_byte_identical(releases, tmp_path):
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    s1 = write_report(releases["current"], a, releases["info"], ROUNDS, releases["previous"])
    s2 = write_report(releases["current"], b, releases["info"], list(reversed(ROUNDS)), releases["previous"])
    assert a.read_bytes() == b.read_bytes()
    assert json.dumps(s1, sort_keys=True) == json.dumps(s2, sort_keys=True)


def test_empty_hand_and_no_rounds(tmp_path):
    rel = tmp_path / "rel"
    info = _write_release(rel, [_row("lift", "alpha", "obj-a", 0, 0, [0.1, 0.2])], empty=(("lift", "gamma"),))
    out = tmp_path / "report.html"
    summary = write_report(rel, out, info, [], None)
    text = out.read_text()
    t = _Tables(text)
    counts = {(r["task"], r["hand"]): r["demonstrations"] for r in _dicts(t.tables["counts"])}
    assert counts == {("lift", "alpha"): "1", ("lift", "gamma"): "0", ("all", ""): "1"}
    assert "objects-gamma" not in t.tables and "No demonstrations of this hand." in text
    assert 'id="no-rounds"' in text and "rounds" not in t.tables
    assert summary["figures"] == 1 == len(t.images)     # alpha's joint histograms only

    # previous release with an empty hand too, and a hand only the previous release has
    prev = tmp_path / "prev"
    _write_release(prev, [_row("lift", "beta", "obj-a", 0, 0, [0.0, 0.0, 0.0])], empty=(("lift", "gamma"),),
                   version="0.1.0")
    summary = write_report(rel, out, info, [], prev)
    d = summary["diversity"]
    assert d["lift/gamma"]["before"] == 0 and d["lift/gamma"]["h_mean_after"] is None
    assert d["lift/beta"]["after"] == 0 and d["lift/beta"]["removed"] == 1
    assert d["lift/beta"]["h_mean_before"] == 0.0 and d["lift/beta"]["nn_within_previous_rad"] is None

    # a release with no data files at all
    bare = tmp_path / "bare"
    (bare / "data").mkdir(parents=True)
    summary = write_report(bare, out, {"name": "x", "version": "0.0.1"}, [], None)
    assert summary["total"] == 0 and summary["figures"] == 0


def test_joint_names_differ(tmp_path):
    rel, prev = tmp_path / "rel", tmp_path / "prev"
    info = _write_release(rel, [_row("lift", "alpha", "obj-a", 0, 0, [0.1, 0.2])])
    _write_release(prev, [_row("lift", "alpha", "obj-a", 0, 0, [0.1, 0.2])], version="0.1.0")
    t = pq.read_table(prev / "data" / "lift" / "alpha" / "part-00000.parquet")
    meta = {**t.schema.metadata, b"dexdata.joint_names": json.dumps({"alpha": ["x0", "x1"]}).encode()}
    pq.write_table(t.replace_schema_metadata(meta), prev / "data" / "lift" / "alpha" / "part-00000.parquet")
    d = write_report(rel, tmp_path / "r.html", info, [], prev)["diversity"]["lift/alpha"]
    assert d["note"] == "joint names differ between the releases" and d["h_mean_after"] is None
    assert (d["before"], d["after"], d["new"]) == (1, 1, 0)


def _publish(root: Path, version: str, with_info: bool = True) -> Path:
    d = root / "name" / version
    (d / "meta").mkdir(parents=True)
    if with_info:
        (d / "meta" / "info.json").write_text("{}")
    return d


def test_previous_release(tmp_path):
    root = tmp_path / "releases"
    assert previous_release(root, "name", "0.1.0") is None                    # no folder at all
    _publish(root, "0.1.0")
    assert previous_release(root, "name", "0.1.0") is None                    # not below itself
    _publish(root, "0.2.0")
    _publish(root, ".0.3.0.x.tmp")
    _publish(root, "0.2.5", with_info=False)
    (root / "name" / "notes").mkdir()
    assert previous_release(root, "name", "0.3.0") == root / "name" / "0.2.0"
    assert previous_release(root, "name", "0.2.0") == root / "name" / "0.1.0"
    assert previous_release(root, "name", "0.2.0-rc1") == root / "name" / "0.1.0"
    _publish(root, "0.9.0")
    _publish(root, "0.10.0")
    assert previous_release(root, "name", "1.0.0") == root / "name" / "0.10.0"
    assert previous_release(root, "name", "0.10.0") == root / "name" / "0.9.0"
    assert previous_release(root, "other", "1.0.0") is None
    with pytest.raises(ReleaseError, match="not MAJOR.MINOR.PATCH"):
        previous_release(root, "name", "latest")


def test_parts_and_info_mismatch(releases, tmp_path):
    """Rows split over two part files are read together; info.json counts that differ are flagged."""
    folder = releases["current"] / "data" / "lift" / "beta"
    t = pq.read_table(folder / "part-00000.parquet")
    pq.write_table(t.slice(0, 1), folder / "part-00000.parquet")
    pq.write_table(t.slice(1), folder / "part-00001.parquet")
    out = tmp_path / "report.html"
    summary = write_report(releases["current"], out, releases["info"], [], None)
    assert summary["by_task_hand"]["lift/beta"] == 3
    assert 'class="warn"' not in out.read_text()
    info = {**releases["info"], "counts": {"by_task_hand": {"lift/beta": 9}}}
    write_report(releases["current"], out, info, [], None)
    assert "meta/info.json counts differ from the data files" in out.read_text()
