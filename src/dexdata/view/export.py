"""``dexdata view --static <release> --out DIR --sample N``: the viewer as static files.

``DIR/index.html`` (the page in static mode), ``viewer.js`` (the bundle), ``data/release.json``,
``data/demos.json`` (the sampled rows and the filter choices), ``data/demos/<n>.json`` (each
scene) and ``mesh/hand/<hand>.glb``, ``mesh/object/<task>/<object_id>.glb``: the same URLs the
server answers, so the one page serves both. The sample is drawn with ``numpy.random.default_rng(seed)``
stratified by task/hand (each group gets its share, at least one demonstration where N allows).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from dexdata.errors import DexdataError
from dexdata.view.index import FILTER_COLUMNS
from dexdata.view.server import Viewer, bundle_path, page_html


def sample_ids(viewer: Viewer, n: int, seed: int = 0) -> list[str]:
    """``n`` demo ids (all when the release holds fewer), spread over the task/hand groups."""
    idx = viewer.release.index
    if idx.num_rows == 0 or n <= 0:
        return []
    ids = np.asarray(idx.column("demo_id").to_pylist(), dtype=object)
    group = np.asarray([f"{t}/{h}" for t, h in zip(idx.column("task").to_pylist(), idx.column("hand").to_pylist())])
    rng = np.random.default_rng(seed)
    names = sorted(set(group))
    share = {g: max(1, n // len(names)) for g in names}
    picked: list[str] = []
    for g in names:
        members = ids[group == g]
        picked.extend(rng.choice(members, size=min(share[g], len(members)), replace=False).tolist())
    rest = np.setdiff1d(ids, picked)
    if len(picked) < n and len(rest):
        picked.extend(rng.choice(rest, size=min(n - len(picked), len(rest)), replace=False).tolist())
    return sorted(picked[:n])


def _write(path: Path, data: bytes | str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def export_static(viewer: Viewer, out: Path, n: int, seed: int = 0, overwrite: bool = False) -> dict[str, Any]:
    """Write the static viewer of ``n`` sampled demonstrations into ``out`` (module docstring)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise DexdataError(f"{out}: not empty (pass --overwrite to replace a previous export)")
        shutil.rmtree(out)
    bundle = bundle_path()
    ids = sample_ids(viewer, n, seed)
    idx = viewer.release.index
    all_ids = idx.column("demo_id").to_pylist() if idx.num_rows else []
    pos = {d: i for i, d in enumerate(all_ids)}
    rows, hands, objects = [], set(), set()
    for k, demo_id in enumerate(ids):
        scene = viewer.scene(demo_id)
        name = f"{k:05d}.json"
        _write(out / "data" / "demos" / name, json.dumps(scene, allow_nan=False))
        i = pos[demo_id]
        row = {c: idx.column(c)[i].as_py() for c in ("demo_id", "task", "hand", "object_id", "split", "round",
                                                      "outcome")}
        row["file"] = name
        rows.append(row)
        hands.add(row["hand"])
        objects.add((row["task"], row["object_id"]))
    for hand in sorted(hands):
        _write(out / "mesh" / "hand" / f"{hand}.glb", viewer.hand(hand).glb)
    for task, obj in sorted(objects):
        _write(out / "mesh" / "object" / task / f"{obj}.glb", viewer.object(task, obj).glb)
    choices = {c: sorted({str(r[c]) for r in rows}) for c in FILTER_COLUMNS}
    _write(out / "data" / "demos.json", json.dumps({"rows": rows, "choices": choices}))
    rel = viewer.release_json()
    rel["num_demos"] = len(rows)
    rel["sampled_from"] = viewer.release.num_demos
    _write(out / "data" / "release.json", json.dumps(rel))
    _write(out / "index.html", page_html("static", f"{rel['name']} {rel['version']} (sample)"))
    shutil.copyfile(bundle, out / "viewer.js")
    return {"out": str(out), "demos": len(rows), "hands": sorted(hands), "objects": len(objects)}
