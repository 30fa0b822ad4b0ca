"""Write a versioned release: ``<root>/<name>/<version>/`` (layout in docs/release.md).

The release is built in a temporary sibling folder and renamed into place whole, so a killed job
leaves no partial release. A published version is immutable: the *content digest* (sha256 over the
data files and ``meta/info.json``, which hold no timestamps, paths or commit ids) of a rebuild is
compared with the published one; equal is a no-op (the published folder is kept as it is),
different is an error naming the version to bump.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from dexdata.assets.index import split_of
from dexdata.errors import ReleaseError  # noqa: F401 (re-exported: the release API raises it)
from dexdata.io import write_json
from dexdata.io import atomic_path
from dexdata.motion.schema import frame_names_of
from dexdata.params import REPO_ROOT
from dexdata.release import provenance
from dexdata.release import schema as rel_schema
from dexdata.release.card import DATA_LICENCE, DESCRIPTION, citation, dataset_card, licence_parts
from dexdata.release.checksums import content_digest, sha256_file, write_checksums
from dexdata.release.croissant import croissant_metadata
from dexdata.release.report import previous_release, write_report
from dexdata.release.verify import DERIVED
from dexdata.sim.schema import ARTICULATION_ENGINE_COLUMNS, LIFT_ENGINE_COLUMNS

log = logging.getLogger(__name__)

KEYS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id")


def _read(path: str | Path, what: str) -> pa.Table:
    path = Path(path)
    if not path.is_file():
        raise ReleaseError(f"{path}: {what} is missing")
    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise ReleaseError(f"{path}: {what} is not a readable Parquet file ({exc})") from exc


def _names(table: pa.Table, path: str | Path, key: str) -> dict[str, list[str]]:
    """A ``dexdata.<key>`` JSON map of the table's schema metadata (hand -> names)."""
    raw = (table.schema.metadata or {}).get(f"dexdata.{key}".encode())
    if raw is None:
        raise ReleaseError(f"{path}: no dexdata.{key} in the schema metadata (not written by dexdata?)")
    return json.loads(raw)


def _split_map(objects_index: str | Path) -> dict[str, str]:
    t = _read(objects_index, "objects index")
    return dict(zip(t.column("object_id").to_pylist(), t.column("split").to_pylist()))


def _constant(value: Any, n: int, type_: pa.DataType) -> pa.Array:
    return pa.repeat(pa.scalar(value, type_), n)


def lift_rows(dataset_path: str | Path, splits: dict[str, str]) -> tuple[pa.Table, dict]:
    """The lift demonstrations of one hand's final round dataset, as release columns (a table
    with the hand's frame width) and the hand's joint/frame names. Column operations in Arrow
    (no Python object per value), so a hand's million demonstrations stay within memory."""
    t = _read(dataset_path, "round dataset")
    (hand_name, joint_names), = _names(t, dataset_path, "joint_names").items()
    frame_names = _names(t, dataset_path, "frame_names")[hand_name]
    num_frames = t.schema.field("frames").type.list_size
    n = t.num_rows
    missing = sorted(set(pc.unique(t.column("object_id")).to_pylist()) - set(splits))
    if missing:
        raise ReleaseError(f"{dataset_path}: objects {missing[:3]} are not in the objects index")
    keys = sorted(splits)
    split = pc.take(pa.array([splits[k] for k in keys], pa.string()),
                    pc.index_in(t.column("object_id"), value_set=pa.array(keys, pa.string())))
    cols = {
        "demo_id": pc.binary_join_element_wise(_constant("lift", n, pa.string()), t.column("demo_id"), "/"),
        "task": _constant("lift", n, pa.string()), "hand": t.column("hand"), "object_id": t.column("object_id"),
        "object_scale_m": t.column("scale_m"), "pose_id": t.column("pose_id"),
        "articulation_joint": _constant("", n, pa.string()), "split": split,
        "round": t.column("round"), "source": t.column("source"), "key_frame": t.column("key_frame"),
        rel_schema.TRAJECTORY: rel_schema.by_dof(t.column("frames"), str(dataset_path)),
        "control_hz": t.column("control_hz"),
        "base_quat_wxyz_world": t.column("base_quat_wxyz_world"),
        "object_pos_world_m": t.column("object_pos_world_m"),
        "object_quat_wxyz_world": t.column("object_quat_wxyz_world"),
        "key_root_pos_world_m": t.column("root_pos_world_m"),
        "key_root_quat_wxyz_world": t.column("root_quat_wxyz_world"),
        "key_joint_pos_rad": _fixed_size(t.column("joint_pos_rad"), len(joint_names), dataset_path),
        "e_task": t.column("e_fc"),
        **{k: t.column(k) for k in ("e_dis", "e_sdf", "e_self", "e_joint", "lift_height_m", "num_contact_fingers")},
        "opening": _constant(float("nan"), n, pa.float64()),
    }
    labelled = all(c in t.schema.names for c in LIFT_ENGINE_COLUMNS)
    if labelled:  # simulate.require: every engine's label; the articulation-only quantity NaN
        cols.update({c: t.column(c) for c in LIFT_ENGINE_COLUMNS})
        cols["engine_opening"] = _nan_lists(t.column("engines"), None)
    schema = rel_schema.release_schema(hand_name, joint_names, frame_names, num_frames, labelled)
    table = pa.Table.from_arrays([cols[f.name] for f in schema], schema=schema)
    return table, {"hand": hand_name, "joint_names": joint_names, "frame_names": frame_names,
                   "num_frames": num_frames, "engine_labels": labelled}


def _fixed_size(col: pa.ChunkedArray, width: int, path: str | Path) -> pa.ChunkedArray:
    """A list column as a fixed-size list of ``width`` (the release stores every vector so)."""
    lengths = pc.list_value_length(col)
    if col.null_count or pc.any(pc.not_equal(lengths, width)).as_py():
        bad = pc.indices_nonzero(pc.fill_null(pc.not_equal(lengths, width), True))[0].as_py()
        raise ReleaseError(f"{path}: row {bad}'s {col.type} value is not {width} values long "
                           "(one per joint of dexdata.joint_names)")
    return col.cast(pa.list_(col.type.value_type, width))


def _nan_lists(engines: pa.ChunkedArray, width: int | None) -> pa.Array:
    """Per row, one NaN per engine (``width`` None) or one NaN vector of ``width`` per engine."""
    lengths = pc.list_value_length(engines).to_numpy(zero_copy_only=False).astype(np.int32)
    offsets = pa.array(np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32))
    total = int(lengths.sum())
    if width is None:
        return pa.ListArray.from_arrays(offsets, pa.array(np.full(total, np.nan), pa.float64()))
    vectors = pa.FixedSizeListArray.from_arrays(pa.array(np.full(total * width, np.nan), pa.float64()), width)
    return pa.ListArray.from_arrays(offsets, vectors)


def articulation_rows(seed_path: str | Path, traj_path: str | Path, sim_path: str | Path,
                      test_fraction: float) -> tuple[pa.Table, dict]:
    """The successful articulation demonstrations of one hand (key poses, trajectories, labels)."""
    seed, traj, sim = _read(seed_path, "articulation key poses"), _read(traj_path, "articulation trajectories"), \
        _read(sim_path, "articulation labels")
    keys = {(r["object_id"], r["hand"], r["grasp_id"]): r for r in seed.to_pylist()}
    trajs = {(r["object_id"], r["hand"], r["grasp_id"]): r for r in traj.to_pylist()}
    frames = frame_names_of(traj.schema)
    (hand_name, frame_names), = frames.items()
    joint_names = _names(seed, seed_path, "joint_names")[hand_name]
    num_frames = traj.schema.field("frames").type.list_size
    rows = [r for r in sim.to_pylist() if r["success"]]
    labelled = all(c in sim.schema.names for c in ARTICULATION_ENGINE_COLUMNS)
    schema = rel_schema.release_schema(hand_name, joint_names, frame_names, num_frames, labelled)
    cols: dict[str, list] = {f.name: [] for f in schema}
    for r in rows:
        k = (r["object_id"], r["hand"], r["grasp_id"])
        if k not in keys or k not in trajs:
            raise ReleaseError(f"{sim_path}: labelled demonstration {k} has no key pose or trajectory")
        g, t = keys[k], trajs[k]
        if len(g["joint_pos_rad"]) != len(joint_names):
            raise ReleaseError(f"{seed_path}: key pose {k} has {len(g['joint_pos_rad'])} joint values, not "
                               f"{len(joint_names)} (one per joint of dexdata.joint_names)")
        cols["demo_id"].append(f"articulation/{hand_name}/{r['object_id']}/1/-1/{r['grasp_id']}")
        cols["task"].append("articulation")
        cols["hand"].append(hand_name)
        cols["object_id"].append(r["object_id"])
        cols["object_scale_m"].append(1.0)
        cols["pose_id"].append(-1)
        cols["articulation_joint"].append(r["joint_name"])
        cols["split"].append(split_of(r["object_id"], test_fraction))
        # the last articulation round's key poses say their round and source (a seed table: 0, seed)
        cols["round"].append(int(g.get("round", 0)))
        cols["source"].append(g.get("source", "seed"))
        cols["key_frame"].append(t["key_frame"])
        cols[rel_schema.TRAJECTORY].append([list(series) for series in zip(*t["frames"])])  # joint-major
        cols["control_hz"].append(t["control_hz"])
        cols["base_quat_wxyz_world"].append(t["base_quat_wxyz_world"])
        cols["object_pos_world_m"].append(t["object_pos_world_m"])
        cols["object_quat_wxyz_world"].append(t["object_quat_wxyz_world"])
        cols["key_root_pos_world_m"].append(g["root_pos_world_m"])
        cols["key_root_quat_wxyz_world"].append(g["root_quat_wxyz_world"])
        cols["key_joint_pos_rad"].append(g["joint_pos_rad"])
        cols["e_task"].append(g["e_tws"])
        for e in ("e_dis", "e_sdf", "e_self", "e_joint"):
            cols[e].append(g[e])
        cols["lift_height_m"].append(float("nan"))
        cols["opening"].append(r["opening"])
        cols["num_contact_fingers"].append(r["num_contact_fingers"])
        if labelled:  # simulate.require: every engine's label; the lift-only quantities NaN
            for c in ARTICULATION_ENGINE_COLUMNS:
                cols[c].append(r[c])
            k_engines = len(r["engines"])
            cols["engine_object_displacement_world_m"].append([[float("nan")] * 3] * k_engines)
            cols["engine_object_displacement_m"].append([float("nan")] * k_engines)
            cols["engine_lift_height_m"].append([float("nan")] * k_engines)
    return pa.Table.from_pydict(cols, schema=schema), {"hand": hand_name, "joint_names": joint_names,
                                                        "frame_names": frame_names, "num_frames": num_frames,
                                                        "engine_labels": labelled}


def write_parts(table: pa.Table, out_dir: Path, rows_per_group: int, rows_per_file: int) -> list[Path]:
    """``part-NNNNN.parquet`` files of at most ``rows_per_file`` rows, row groups of ``rows_per_group``
    (deterministic: rows sorted by demo_id, no timestamps; the per-column encodings, zstd and page
    checksums of :func:`dexdata.release.schema.write_options`, all lossless)."""
    table = table.sort_by("demo_id")
    options = rel_schema.write_options(table.schema)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, start in enumerate(range(0, max(1, table.num_rows), rows_per_file)):
        path = out_dir / f"part-{i:05d}.parquet"
        pq.write_table(table.slice(start, rows_per_file), path, row_group_size=rows_per_group, **options)
        paths.append(path)
    return paths


def _features(layouts: dict[tuple[str, str], dict], engine_labels: bool = False) -> dict[str, Any]:
    """LeRobot-style feature descriptions, per (task, hand) where shapes differ."""
    out = {}
    for f in rel_schema.BASE_FIELDS + (rel_schema.ENGINE_FIELDS if engine_labels else []):
        out[f.name] = {"dtype": str(f.type), "unit": f.metadata[b"unit"].decode(), "doc": f.metadata[b"doc"].decode()}
    out[rel_schema.TRAJECTORY] = {
        "dtype": "float32", "unit": "m | rad",
        "layout": "joint-major: per DoF (names, the frame-name order) one series of N_frames values; "
                  "shape [N_DOF, N_frames]",
        "per": {f"{task}/{hand}": {"shape": [len(lay["frame_names"]), lay["num_frames"]], "names": lay["frame_names"]}
                for (task, hand), lay in sorted(layouts.items())}}
    out["key_joint_pos_rad"]["per"] = {f"{task}/{hand}": {"shape": [len(lay["joint_names"])],
                                                          "names": lay["joint_names"]}
                                       for (task, hand), lay in sorted(layouts.items())}
    return out


def _counts(tables: dict[tuple[str, str], pa.Table]) -> dict[str, Any]:
    out: dict[str, Any] = {"total": 0, "by_task_hand": {}, "by_split": {}, "by_round": {}}
    for (task, hand), t in sorted(tables.items()):
        n = t.num_rows
        out["total"] += n
        out["by_task_hand"][f"{task}/{hand}"] = n
        for col, key in (("split", "by_split"), ("round", "by_round")):
            for v in t.column(col).to_pylist():
                k = f"{task}/{hand}/{v}"
                out[key][k] = out[key].get(k, 0) + 1
    return out


def git_date(repo: Path) -> str | None:
    """Commit date (YYYY-MM-DD) of the checkout's HEAD, or None outside a git checkout."""
    try:
        return subprocess.run(["git", "-C", str(repo), "log", "-1", "--format=%cs"], capture_output=True, text=True,
                              check=True).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


def _asset_hashes(workdir: Path) -> dict[str, str]:
    assets = workdir / "assets"
    return {p.relative_to(workdir).as_posix(): sha256_file(p) for p in sorted(assets.rglob("*"))
            if p.is_file() and not p.name.startswith(".")}


def licence_lines(licences: dict[str, str]) -> list[str]:
    """The licence terms of a release (Croissant ``license``): the generated data's, then each hand model's."""
    return [f"Demonstrations and procedural objects: {DATA_LICENCE} (generated by dexdata)",
            *[f"{h} hand model: {lic}" for h, lic in sorted(licences.items())]]


def _copy_report(release: Path, out: str | Path | None) -> None:
    if out is None:
        return

    with atomic_path(out) as tmp:
        shutil.copyfile(release / "report.html", tmp)


def _published_as_is(target: Path, version: str, digest: str, files: dict[str, str]) -> dict[str, Any]:
    """The rebuild of a published version: same content, the receipt of a no-op (derived files that
    came out differently, e.g. after ``release.url`` changed, are named in a warning and kept as
    published); other content, an error asking for a new version."""
    manifest = target / "meta" / "manifest.json"
    try:
        old = json.loads(manifest.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ReleaseError(f"{target}: exists but is not a readable dexdata release ({manifest}: {exc}); "
                           "remove it or bump release.version") from exc
    if old.get("content_sha256") != digest:
        raise ReleaseError(f"{target}: version {version} is already published with other content "
                           f"(content sha256 {str(old.get('content_sha256', '?'))[:12]} != {digest[:12]}); "
                           "bump release.version to publish this build")
    published = old.get("files_sha256", {})
    differ = sorted(k for k in DERIVED if k in files and published.get(k) != files[k])
    if differ:
        log.warning("%s: same content as the published version, but %s came out differently (metadata such as "
                    "release.url or release.date_published, or the report's previous version, changed); the "
                    "published files stay as they are: bump release.version to publish new ones",
                    target, ", ".join(differ))
    else:
        log.info("%s: same content as the published version, nothing written", target)
    return {"path": str(target), "content_sha256": digest, "written": False, "derived_differ": differ}


def build_release(name: str, version: str, root: str | Path, lift_datasets: Sequence[str | Path],
                  articulation: Sequence[tuple[str | Path, str | Path, str | Path]], objects_index: str | Path,
                  test_fraction: float, workdir: str | Path, generate_summary: str | Path | None,
                  config: dict[str, Any], licences: dict[str, str], out_receipt: str | Path,
                  rows_per_group: int = 4096, rows_per_file: int = 100_000,
                  repo: str | Path | None = None, date_published: str | None = None,
                  url: str | None = None, out_report: str | Path | None = None) -> dict[str, Any]:
    """Gather every accepted demonstration and publish ``<root>/<name>/<version>/`` (module doc).
    ``out_report``: where to copy the published ``report.html`` (the rule's tagged output)."""
    src = Path(__file__).resolve().parents[1]  # the package tree that runs (code_sha256)
    target = Path(root) / name / version
    splits = _split_map(objects_index)
    tables: dict[tuple[str, str], pa.Table] = {}
    layouts: dict[tuple[str, str], dict] = {}
    for p in lift_datasets:
        t, lay = lift_rows(p, splits)
        tables[("lift", lay["hand"])], layouts[("lift", lay["hand"])] = t, lay
    for seed, traj, sim in articulation:
        t, lay = articulation_rows(seed, traj, sim, test_fraction)
        tables[("articulation", lay["hand"])], layouts[("articulation", lay["hand"])] = t, lay
    rates = {t.column("control_hz").to_pylist()[0] for t in tables.values() if t.num_rows}
    labelled = {lay["engine_labels"] for lay in layouts.values()}
    if len(labelled) > 1:
        raise ReleaseError("some inputs carry the engine label columns (simulate.require) and some do not: "
                           f"{sorted(f'{t}/{h}' for (t, h), lay in layouts.items() if lay['engine_labels'])} do "
                           "(inputs of two configs)")
    engine_labels = labelled == {True}
    format_version = rel_schema.format_version(engine_labels)
    info = {"format_version": format_version, "name": name, "version": version,
            "fps": rates.pop() if len(rates) == 1 else sorted(rates),
            "counts": _counts(tables), "features": _features(layouts, engine_labels),
            "files": "data/<task>/<hand>/part-NNNNN.parquet"}
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{version}.", suffix=".tmp", dir=target.parent))
    try:
        files: dict[str, str] = {}
        for (task, hand), t in sorted(tables.items()):
            for p in write_parts(t, tmp / "data" / task / hand, rows_per_group, rows_per_file):
                files[p.relative_to(tmp).as_posix()] = sha256_file(p)
        (tmp / "meta").mkdir()
        write_json(tmp / "meta" / "info.json", info)
        files["meta/info.json"] = sha256_file(tmp / "meta" / "info.json")
        digest = content_digest(files)
        summary = json.loads(Path(generate_summary).read_text()) if generate_summary else {}
        checkout = Path(repo or REPO_ROOT)
        git = provenance.git_info(checkout)
        date = date_published or git_date(checkout)
        cite = citation(name, version, url or git["url"], date[:4] if date else None, digest)
        sources = config.get("objects", {}).get("sources", [])
        (tmp / "README.md").write_text(dataset_card(
            name, version, info, licences, url, {f"{t}/{h}": lay for (t, h), lay in layouts.items()}, sources,
            cite, engine_labels))
        files["README.md"] = sha256_file(tmp / "README.md")
        write_json(tmp / "croissant.json", croissant_metadata(
            name, version, DESCRIPTION, licence_lines(licences),
            {k: v for k, v in files.items() if k.startswith("data/")},
            {k: t.schema for k, t in tables.items()},
            {k: len(lay["joint_names"]) for k, lay in layouts.items()}, cite, date, url))
        files["croissant.json"] = sha256_file(tmp / "croissant.json")
        previous = previous_release(Path(root), name, version)
        report = write_report(tmp, tmp / "report.html", info, summary.get("rounds", []), previous, Path(workdir))
        files["report.html"] = sha256_file(tmp / "report.html")
        if target.exists():
            receipt = _published_as_is(target, version, digest, files)
            _copy_report(target if (target / "report.html").is_file() else tmp, out_report)
            write_json(out_receipt, receipt)
            return receipt
        manifest = {
            "format_version": format_version, "name": name, "version": version,
            "content_sha256": digest, "git": git,
            "config": config, "config_sha256": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest(),
            "seed": config.get("seed"), "device": config.get("device"),
            "versions": provenance.versions(src, provenance.description_packages(config)),
            "platform": provenance.platform_info(), "compute": provenance.compute_devices(Path(workdir)),
            "code_sha256": provenance.code_hashes(src, checkout),
            "sources_sha256": provenance.source_hashes(config, checkout),
            "inputs_sha256": _asset_hashes(Path(workdir)), "files_sha256": files,
            "licences": {"data": DATA_LICENCE, "hands": dict(sorted(licences.items())),
                         "terms": {part: {"spdx": t.spdx, "huggingface": t.hf, "terms": t.summary}
                                   for part, t in licence_parts(licences, sources).items()}},
            "citation": cite,
            "rounds": summary.get("rounds", []),
            "previous_release": previous.name if previous else None, "report": report,
        }
        write_json(tmp / "meta" / "manifest.json", manifest)
        write_checksums(tmp)  # SHA256SUMS: every file, the manifest included (docs/release.md)
        for p in [tmp, *tmp.rglob("*")]:  # mkdtemp makes 0700: a published release is world-readable
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
        os.replace(tmp, target)
    finally:  # a no-op, a refusal or a failure leaves no temp folder behind
        shutil.rmtree(tmp, ignore_errors=True)
    receipt = {"path": str(target), "content_sha256": digest, "written": True, "counts": info["counts"]}
    _copy_report(target, out_report)
    write_json(out_receipt, receipt)
    log.info("%s: published %d demonstrations", target, info["counts"]["total"])
    return receipt
