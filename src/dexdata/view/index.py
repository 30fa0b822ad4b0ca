"""The demonstration index of a release, and one demonstration read through it.

The index holds the small columns of every row (``INDEX_COLUMNS``) and where the row lives: its part
file, row group and row within the group. It is built once by reading only those columns (no
trajectory is decoded) and cached as ``<cache>/<content_sha256>.parquet`` (a release is immutable:
its content digest names its content); a cached index whose row count disagrees with the part files'
footers is rebuilt. Loading a demonstration then reads one row group of one file (``release.rows_per_group``
rows) and slices one row: no scan of the release.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from dexdata.errors import ReleaseError
from dexdata.io import atomic_path
from dexdata.release.verify import format_of, release_info, release_manifest

INDEX_COLUMNS = ["demo_id", "task", "hand", "object_id", "object_scale_m", "split", "round", "source",
                 "key_frame", "lift_height_m", "opening", "num_contact_fingers", "e_task"]

FILTER_COLUMNS = ("task", "hand", "object_id", "split", "round", "outcome")

INDEX_VERSION = "1"


def default_cache_dir() -> Path:
    """``$DEXDATA_VIEW_CACHE``, else ``$XDG_CACHE_HOME/dexdata/view`` (``~/.cache/dexdata/view``)."""
    if os.environ.get("DEXDATA_VIEW_CACHE"):
        return Path(os.environ["DEXDATA_VIEW_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dexdata" / "view"


def part_files(release_dir: Path) -> list[Path]:
    return sorted((release_dir / "data").glob("*/*/part-*.parquet"))


def _outcome(table: pa.Table) -> pa.Array:
    """Every row of a release is a demonstration the simulator accepted (docs/release.md; with the
    cross-engine labels, one every required engine accepted): the outcome of a row is ``success``."""
    return pa.array(["success"] * table.num_rows, pa.string())


def _index_one(path: Path, rel: str) -> pa.Table:
    try:
        f = pq.ParquetFile(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise ReleaseError(f"{path}: not a readable Parquet file ({exc})") from exc
    missing = [c for c in INDEX_COLUMNS if c not in f.schema_arrow.names]
    if missing:
        raise ReleaseError(f"{path}: not a release part file: columns {missing} missing")
    parts = []
    for g in range(f.metadata.num_row_groups):
        t = f.read_row_group(g, columns=INDEX_COLUMNS)
        n = t.num_rows
        t = t.append_column("outcome", _outcome(t))
        t = t.append_column("file", pa.array([rel] * n, pa.string()))
        t = t.append_column("row_group", pa.array(np.full(n, g, np.int32)))
        t = t.append_column("row", pa.array(np.arange(n, dtype=np.int32)))
        parts.append(t)
    if not parts:
        return None
    return pa.concat_tables(parts)


def build_index(release_dir: Path) -> pa.Table:
    """The index of every part file (small columns, file, row group, row), sorted by demo_id."""
    tables = [t for p in part_files(release_dir)
              if (t := _index_one(p, p.relative_to(release_dir).as_posix())) is not None]
    if not tables:
        schema = pa.schema([(c, pa.string()) for c in ("demo_id", "task", "hand", "object_id")])
        return pa.table({c: pa.array([], pa.string()) for c in schema.names})
    t = pa.concat_tables(tables)
    return t.take(pc.sort_indices(t, [("demo_id", "ascending")]))


@dataclass
class Release:
    """An opened release: its folder, info.json, manifest and the demonstration index."""

    path: Path
    info: dict[str, Any]
    manifest: dict[str, Any]
    index: pa.Table
    index_path: Path | None

    @property
    def num_demos(self) -> int:
        return self.index.num_rows

    @cached_property
    def choices(self) -> dict[str, list[str]]:
        """The values each filter column takes (computed once: the page's drop-downs)."""
        t = self.index
        return {c: sorted(str(v) for v in pc.unique(t.column(c)).to_pylist()) if t.num_rows else []
                for c in FILTER_COLUMNS if c in t.column_names}


def open_release(path: str | Path, cache_dir: Path | None = None) -> Release:
    """Check that ``path`` is a release of a format this dexdata reads, then load (or build and cache)
    its index. ``cache_dir=None``: :func:`default_cache_dir`."""
    path = Path(path)
    if not path.is_dir():
        raise ReleaseError(f"{path}: not a dexdata release (no such folder)")
    manifest = release_manifest(path)
    info = release_info(path)
    format_of(path)
    if not (path / "data").is_dir():
        raise ReleaseError(f"{path}: not a dexdata release (no data/ folder)")
    cache = default_cache_dir() if cache_dir is None else Path(cache_dir)
    digest = str(manifest.get("content_sha256") or "")
    index_path = cache / f"{digest}-v{INDEX_VERSION}.parquet" if digest else None
    footer_rows = sum(pq.ParquetFile(p).metadata.num_rows for p in part_files(path))
    index = None
    if index_path is not None and index_path.is_file():
        index = pq.read_table(index_path)
        if index.num_rows != footer_rows:
            index = None
    if index is None:
        index = build_index(path)
        if index_path is not None:
            index_path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(index_path) as tmp:
                pq.write_table(index, tmp)
    return Release(path=path, info=info, manifest=manifest, index=index, index_path=index_path)


def list_demos(release: Release, filters: dict[str, str], offset: int = 0, limit: int = 200) -> dict[str, Any]:
    """Rows of the index matching every filter (column -> value, as strings), a page of them, and the
    values each filter column takes (for the page's drop-downs)."""
    t = release.index
    if t.num_rows:
        mask = None
        for col, value in filters.items():
            if col not in FILTER_COLUMNS:
                raise ValueError(f"unknown filter {col!r} (one of {', '.join(FILTER_COLUMNS)})")
            if value in ("", None):
                continue
            m = pc.equal(pc.cast(t.column(col), pa.string()), value)
            mask = m if mask is None else pc.and_(mask, m)
        if mask is not None:
            t = t.filter(mask)
    page = t.slice(offset, limit)
    cols = [c for c in ("demo_id", "task", "hand", "object_id", "split", "round", "outcome") if c in page.column_names]
    return {"total": t.num_rows, "offset": offset, "rows": page.select(cols).to_pylist(), "choices": release.choices}


def read_demo(release: Release, demo_id: str) -> dict[str, Any]:
    """One demonstration's full row (trajectory included) and its part file's metadata, read by its
    index entry (one row group)."""
    ids = release.index.column("demo_id") if release.index.num_rows else pa.array([], pa.string())
    hit = pc.index(ids, demo_id).as_py()
    if hit < 0:
        raise KeyError(f"{release.path}: no demonstration {demo_id!r}")
    entry = {c: release.index.column(c)[hit].as_py() for c in ("file", "row_group", "row")}
    path = release.path / entry["file"]
    if not path.is_file():
        raise ReleaseError(f"{path}: part file missing (listed in the index of {release.path})")
    f = pq.ParquetFile(path)
    row = f.read_row_group(entry["row_group"]).slice(entry["row"], 1).to_pylist()[0]
    if row["demo_id"] != demo_id:
        raise ReleaseError(f"{path}: row group {entry['row_group']} row {entry['row']} is {row['demo_id']!r}, "
                           f"not {demo_id!r}: the cached index {release.index_path} is stale; delete it")
    meta = {k.decode(): v.decode() for k, v in (f.schema_arrow.metadata or {}).items()}
    return {"row": row, "meta": meta}
