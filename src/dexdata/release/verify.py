"""Reading and checking a release: ``verify_release``, ``release_info``, ``load_release``.

What a reader trusts (docs/release.md, "Verification"): ``SHA256SUMS`` lists every file with its
sha256, ``meta/manifest.json`` among them; the manifest lists every other file's sha256 and the
content digest. :func:`verify_release` checks all of it; :func:`load_release` checks the metadata
files and the data files it reads (a hash pass over those files only), refuses a data file that
is not listed or a listed one that is missing, and checks the format version first.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from dexdata.errors import ReleaseError
from dexdata.release.checksums import CHECKSUMS, content_digest, read_checksums, release_files, sha256_file
from dexdata.release.schema import (BASE_FIELDS, ENGINE_FIELDS, READ_MAJOR, TRAJECTORY_COLUMNS,
                                    check_format_version)

MANIFEST, INFO = "meta/manifest.json", "meta/info.json"
# files derived from the content (listed with their sha256 in the manifest, outside the content digest)
DERIVED = ("README.md", "croissant.json", "report.html")


def release_manifest(path: str | Path) -> dict[str, Any]:
    """``meta/manifest.json`` of a release (provenance and every file's sha256)."""
    path = Path(path)
    m = path / MANIFEST
    if not m.is_file():
        raise ReleaseError(f"{path}: not a dexdata release (no meta/manifest.json)")
    try:
        return json.loads(m.read_text())
    except json.JSONDecodeError as exc:
        raise ReleaseError(f"{m}: not valid JSON ({exc})") from exc


def release_info(path: str | Path) -> dict[str, Any]:
    """``meta/info.json`` of a release (counts per task/hand, split and round; features; fps), as
    written: no check (:func:`metadata_problems` and :func:`count_problems` check it)."""
    path = Path(path)
    info = path / INFO
    if not info.is_file():
        raise ReleaseError(f"{path}: not a dexdata release (no meta/info.json)")
    try:
        return json.loads(info.read_text())
    except json.JSONDecodeError as exc:
        raise ReleaseError(f"{info}: not valid JSON ({exc})") from exc


def _info_if_any(path: Path) -> dict[str, Any] | None:
    """info.json, or None where it is missing or not JSON (a problem the checksums name)."""
    try:
        return release_info(path)
    except ReleaseError:
        return None


def format_of(path: str | Path) -> tuple[int, int]:
    """The release's format version from ``meta/info.json``, checked (schema.check_format_version)."""
    return check_format_version(release_info(path).get("format_version"), str(Path(path) / INFO))


def _file_problems(path: Path, rels: Iterable[str], listed: dict[str, str]) -> list[str]:
    out = []
    for rel in sorted(rels):
        f = path / rel
        if rel not in listed:
            out.append(f"{f}: not listed in the manifest")
        elif not f.is_file():
            out.append(f"{f}: listed in the manifest but missing")
        elif sha256_file(f) != listed[rel]:
            out.append(f"{f}: sha256 differs from the manifest")
    return out


def metadata_problems(path: str | Path) -> list[str]:
    """Problems of the metadata files alone: ``SHA256SUMS`` present and well formed, the manifest's
    and ``meta/info.json``'s sha256 as listed, the two lists agree, the content digest, the format
    version of info.json and the manifest. Reads no data file."""
    path = Path(path)
    manifest = release_manifest(path)
    try:
        sums = read_checksums(path)
    except ReleaseError as exc:
        return [str(exc)]
    problems = []
    files = manifest.get("files_sha256", {})
    if MANIFEST not in sums:
        problems.append(f"{path / CHECKSUMS}: does not list {MANIFEST}")
    elif sha256_file(path / MANIFEST) != sums[MANIFEST]:
        problems.append(f"{path / MANIFEST}: sha256 differs from {CHECKSUMS} (the manifest was edited)")
    for rel in sorted(set(files) | set(sums) - {MANIFEST}):
        if files.get(rel) != sums.get(rel):
            problems.append(f"{path / rel}: the manifest and {CHECKSUMS} disagree on its sha256"
                            + ("" if rel in files and rel in sums else
                               f" (listed only in {'the manifest' if rel in files else CHECKSUMS})"))
    problems += _file_problems(path, [INFO], files)
    content = {k: v for k, v in files.items() if k not in DERIVED}
    if content_digest(content) != manifest.get("content_sha256"):
        problems.append(f"{path}: content sha256 differs from the manifest's")
    info = _info_if_any(path)
    info_fmt = None if info is None else info.get("format_version")
    if info is not None and manifest.get("format_version") != info_fmt:
        problems.append(f"{path / MANIFEST}: format_version {manifest.get('format_version')!r} differs from "
                        f"{INFO}'s {info_fmt!r}")
    return problems


def count_problems(path: str | Path) -> list[str]:
    """``meta/info.json``'s counts against the data files' row counts (Parquet footers only)."""
    path = Path(path)
    info = _info_if_any(path)
    if info is None:
        return []
    counts = info.get("counts", {})
    rows: dict[str, int] = {}
    problems = []
    for f in sorted((path / "data").glob("*/*/part-*.parquet")):
        try:
            n = pq.ParquetFile(f).metadata.num_rows
        except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
            problems.append(f"{f}: not a readable Parquet file ({exc})")
            continue
        key = f"{f.parent.parent.name}/{f.parent.name}"
        rows[key] = rows.get(key, 0) + n
    declared = counts.get("by_task_hand", {})
    for key in sorted(set(declared) | set(rows)):
        if declared.get(key, 0) != rows.get(key, 0):
            problems.append(f"{path / INFO}: counts.by_task_hand[{key!r}] is {declared.get(key, 0)}, the data files "
                            f"hold {rows.get(key, 0)} rows")
    if counts.get("total") != sum(rows.values()):
        problems.append(f"{path / INFO}: counts.total is {counts.get('total')}, the data files hold "
                        f"{sum(rows.values())} rows")
    return problems


def verify_release(path: str | Path) -> list[str]:
    """Every problem of a release (empty list: it verifies): the metadata (:func:`metadata_problems`),
    every listed file's sha256, a file not listed, ``croissant.json``'s sha256 against the
    manifest's, each data file's columns and format version against ``meta/info.json``, and
    info.json's counts against the data files."""
    path = Path(path)
    manifest = release_manifest(path)
    problems = metadata_problems(path)
    files = manifest.get("files_sha256", {})
    present = set(release_files(path)) - {MANIFEST}
    problems += [p for p in _file_problems(path, present | set(files) - {INFO}, files) if p not in problems]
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
    fmt = str((_info_if_any(path) or {}).get("format_version"))
    major = int(fmt.split(".")[0]) if fmt.split(".")[0].isdigit() else READ_MAJOR
    # the trajectory column of info.json's format (1.x trajectory, 2.x trajectory_by_dof)
    names = {f.name for f in BASE_FIELDS} | {TRAJECTORY_COLUMNS.get(major, TRAJECTORY_COLUMNS[READ_MAJOR])}
    labelled = names | {f.name for f in ENGINE_FIELDS}  # format x.1: with the engine labels (simulate.require)
    for rel in sorted(k for k in files if k.startswith("data/") and k.endswith(".parquet")):
        f = path / rel
        if not f.is_file():
            continue
        try:
            schema = pq.read_schema(f)
        except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
            problems.append(f"{f}: not a readable Parquet file ({exc})")
            continue
        cols = set(schema.names)
        want = labelled if "engines" in cols else names
        if cols != want:
            problems.append(f"{f}: columns differ from the release schema (missing {sorted(want - cols)}, "
                            f"extra {sorted(cols - want)})")
        file_fmt = (schema.metadata or {}).get(b"dexdata.format_version", b"").decode()
        if file_fmt != fmt:
            problems.append(f"{f}: format version {file_fmt or '(none)'} differs from {INFO}'s {fmt}")
    problems += [p for p in count_problems(path) if p not in problems]
    return problems


def _raise(path: Path, problems: list[str], what: str) -> None:
    if problems:
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise ReleaseError(f"{path}: {what} does not verify: " + "; ".join(problems[:5]) + more
                           + " (verify=False reads it unchecked; `dexdata verify` lists every problem)")


def check_reads(path: str | Path, data_files: Iterable[Path], task: str | None = None,
                hand: str | None = None) -> None:
    """Raise one ReleaseError with every problem of what a reader is about to read: the metadata
    (:func:`metadata_problems`), each of ``data_files`` (listed, sha256), and a listed data file of
    the selected ``task``/``hand`` that is missing."""
    path = Path(path)
    files = release_manifest(path).get("files_sha256", {})
    problems = metadata_problems(path)
    rels = {f.relative_to(path).as_posix() for f in data_files}
    wanted = {k for k in files if k.startswith("data/") and k.endswith(".parquet")
              and k.split("/")[1] == (task or k.split("/")[1]) and k.split("/")[2] == (hand or k.split("/")[2])}
    problems += _file_problems(path, rels | wanted, files)
    _raise(path, problems, "the release")


def load_release(path: str | Path, task: str | None = None, hand: str | None = None, as_pandas: bool = False,
                 verify: bool = True):
    """The release's demonstrations as a ``pyarrow.dataset.Dataset`` (or a pandas frame), optionally
    one task and/or hand. Frame widths differ between hands: load one hand for a single table of
    trajectories (``dexdata.release.schema.trajectory_frames`` reads them as frames, either format:
    2.x ``trajectory_by_dof``, 1.x ``trajectory``). The format version is checked first; ``verify``
    (default): the metadata files and the data files read are checked against the checksums
    (:func:`check_reads`), so a changed, unlisted or missing part file is a ReleaseError naming it;
    ``verify=False`` reads what is there."""
    path = Path(path)
    format_of(path)
    files = sorted((path / "data").glob(f"{task or '*'}/{hand or '*'}/part-*.parquet"))
    if verify:
        check_reads(path, files, task, hand)
    if not files:
        raise ReleaseError(f"{path}: no data files for task {task or 'any'}, hand {hand or 'any'}")
    if hand is None and len({f.parent.name for f in files}) > 1:
        wide = {*TRAJECTORY_COLUMNS.values(), "key_joint_pos_rad"}  # widths differ between hands
        tables = []
        for f in files:
            t = pq.read_table(f)
            tables.append(t.drop_columns([c for c in t.column_names if c in wide]))
        data = ds.dataset(pa.concat_tables(tables, promote_options="permissive"))
    else:
        data = ds.dataset([str(f) for f in files], format="parquet")
    return data.to_table().to_pandas() if as_pandas else data
