"""Reading and checking a release: ``verify_release``, ``release_info``, ``load_release``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from dexdata.errors import ReleaseError
from dexdata.release.schema import BASE_FIELDS, ENGINE_FIELDS
from dexdata.release.stage import content_digest, DERIVED, sha256_file


def release_manifest(path: str | Path) -> dict[str, Any]:
    """``meta/manifest.json`` of a release (provenance and every file's sha256)."""
    path = Path(path)
    m = path / "meta" / "manifest.json"
    if not m.is_file():
        raise ReleaseError(f"{path}: not a dexdata release (no meta/manifest.json)")
    try:
        return json.loads(m.read_text())
    except json.JSONDecodeError as exc:
        raise ReleaseError(f"{m}: not valid JSON ({exc})") from exc


def verify_release(path: str | Path) -> list[str]:
    """Every problem of a release (empty list: it verifies): a file listed in the manifest that is
    missing or whose sha256 differs, a data file not listed, the content digest, and each data
    file's columns against ``meta/info.json``'s features."""
    path = Path(path)
    manifest = release_manifest(path)
    problems = []
    files = manifest.get("files_sha256", {})
    for rel, digest in sorted(files.items()):
        f = path / rel
        if not f.is_file():
            problems.append(f"{f}: listed in the manifest but missing")
        elif sha256_file(f) != digest:
            problems.append(f"{f}: sha256 differs from the manifest")
    listed = set(files)
    for f in sorted((path / "data").rglob("*")):
        if f.is_file() and f.relative_to(path).as_posix() not in listed:
            problems.append(f"{f}: not listed in the manifest")
    content = {k: v for k, v in files.items() if k not in DERIVED}
    if content_digest(content) != manifest.get("content_sha256"):
        problems.append(f"{path}: content sha256 differs from the manifest's")
    croissant = path / "croissant.json"
    if croissant.is_file():
        try:
            doc = json.loads(croissant.read_text())
        except json.JSONDecodeError as exc:
            doc = {}
            problems.append(f"{croissant}: not valid JSON ({exc})")
        for obj in doc.get("distribution", []):
            if obj.get("@type") == "cr:FileObject" and files.get(obj.get("contentUrl")) != obj.get("sha256"):
                problems.append(f"{croissant}: sha256 of {obj.get('contentUrl')} differs from the manifest's")
    names = {f.name for f in BASE_FIELDS} | {"trajectory"}
    labelled = names | {f.name for f in ENGINE_FIELDS}  # format 1.1: with the engine labels (simulate.require)
    for rel in sorted(k for k in files if k.startswith("data/") and k.endswith(".parquet")):
        f = path / rel
        if not f.is_file():
            continue
        try:
            cols = set(pq.read_schema(f).names)
        except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
            problems.append(f"{f}: not a readable Parquet file ({exc})")
            continue
        want = labelled if "engines" in cols else names
        if cols != want:
            problems.append(f"{f}: columns differ from the release schema (missing {sorted(want - cols)}, "
                            f"extra {sorted(cols - want)})")
    return problems


def release_info(path: str | Path) -> dict[str, Any]:
    """``meta/info.json`` of a release (counts per task/hand, split and round; features; fps)."""
    path = Path(path)
    info = path / "meta" / "info.json"
    if not info.is_file():
        raise ReleaseError(f"{path}: not a dexdata release (no meta/info.json)")
    try:
        return json.loads(info.read_text())
    except json.JSONDecodeError as exc:
        raise ReleaseError(f"{info}: not valid JSON ({exc})") from exc


def load_release(path: str | Path, task: str | None = None, hand: str | None = None, as_pandas: bool = False):
    """The release's demonstrations as a ``pyarrow.dataset.Dataset`` (or a pandas frame), optionally
    one task and/or hand. Frame widths differ between hands: load one hand for a single table of
    trajectories."""
    import pyarrow.dataset as ds

    path = Path(path)
    release_info(path)
    files = sorted((path / "data").glob(f"{task or '*'}/{hand or '*'}/part-*.parquet"))
    if not files:

        raise ReleaseError(f"{path}: no data files for task {task or 'any'}, hand {hand or 'any'}")
    if hand is None and len({f.parent.name for f in files}) > 1:
        tables = [pq.read_table(f).drop_columns(["trajectory", "key_joint_pos_rad"]) for f in files]
        import pyarrow as pa

        data = ds.dataset(pa.concat_tables(tables, promote_options="permissive"))
    else:
        data = ds.dataset([str(f) for f in files], format="parquet")
    return data.to_table().to_pandas() if as_pandas else data
