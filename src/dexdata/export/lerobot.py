"""Export a release's trajectories as LeRobot datasets (LeRobotDataset v3.0 layout, docs/export.md).

One LeRobot dataset per hand (the state width differs between hands), both tasks in it, one episode
per demonstration, episodes sorted by ``demo_id``::

    <out>/                                  (--hand H; without it one such folder per hand: <out>/<hand>/)
      data/chunk-000/file-000.parquet       one row per frame: observation.state, action, timestamp,
                                            frame_index, episode_index, index, task_index
      meta/info.json                        codebase_version v3.0, counts, fps, path templates, features
      meta/stats.json                       per feature: min, max, mean, std, count, q01 ... q99
      meta/tasks.parquet                    task string (index "task") -> task_index
      meta/episodes/chunk-000/file-000.parquet  one row per episode: where its frames are, its stats,
                                            and the release's demo_id, object_id, split, ...
      meta/dexdata.json                     provenance: the source release and the conventions used
      README.md                             dataset card (Hugging Face front matter)

``observation.state`` is frame t of the release trajectory (joint targets: root x, y, z, a, b, c,
then the actuated joints; read with :func:`dexdata.release.schema.trajectory_frames`, so format 1.x
``trajectory`` and 2.x ``trajectory_by_dof`` give the same frames) and ``action`` is frame t + 1
(the last frame repeats). The output is
written in a temporary sibling folder and renamed into place whole; two exports of one release are
byte-identical (fixed order, fixed row groups, no timestamps or paths in the files).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata import __version__
from dexdata.errors import DexdataError, ReleaseError
from dexdata.io import atomic_dir
from dexdata.release.card import citation, licence_parts, licence_text, overall
from dexdata.release.schema import ENGINE_FIELDS, check_format_version, trajectory_frames, trajectory_layout
from dexdata.release.verify import release_info, release_manifest, verify_release

log = logging.getLogger(__name__)

CODEBASE_VERSION = "v3.0"  # LeRobot's dataset format version (lerobot.datasets CODEBASE_VERSION)
EXPORT_FORMAT_VERSION = "1.0"  # this exporter's conventions (meta/dexdata.json)

DEFAULT_CHUNK_SIZE = 1000  # files per chunk-NNN folder
DEFAULT_DATA_FILE_SIZE_IN_MB = 100  # a data (or episodes) file is closed before it passes this size
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 500  # recorded in info.json as LeRobot does; there are no videos

CHUNK_FILE_PATTERN = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE_PATTERN + ".parquet"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE_PATTERN + ".parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
PROVENANCE_PATH = "meta/dexdata.json"
CARD_PATH = "README.md"

STATE, ACTION = "observation.state", "action"
DEFAULT_FEATURES = {  # LeRobot's DEFAULT_FEATURES, in its order
    "timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64", "task_index": "int64",
}
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # LeRobot's DEFAULT_QUANTILES -> stats keys q01 ... q99
QUANTILE_BINS = 5000  # LeRobot's RunningQuantileStats histogram bins
STAT_KEYS = ("min", "max", "mean", "std", "count") + tuple(f"q{round(q * 100):02d}" for q in QUANTILES)

TASKS = ("articulation", "lift")
EPISODE_EXTRAS = [  # release columns carried into the episodes table, per episode
    ("demo_id", pa.string()), ("object_id", pa.string()), ("object_scale_m", pa.float64()), ("pose_id", pa.int32()),
    ("articulation_joint", pa.string()), ("split", pa.string()), ("round", pa.int32()), ("source", pa.string()),
    ("key_frame", pa.int32()),
]
# and the trajectory column of the file's format (trajectory_layout: trajectory_by_dof, or 1.x trajectory)
READ_COLUMNS = ["task", "hand", "control_hz"] + [name for name, _ in EPISODE_EXTRAS]
# a release of format 1.1 (simulate.require): every engine's label, carried into the episodes table too
ENGINE_EXTRAS = [(f.name, f.type) for f in ENGINE_FIELDS]
READ_BATCH = 1024  # release rows (episodes) read at once
EPISODES_PER_GROUP = 1000  # row group size of the episodes table (the data files have one per episode)


class ExportError(DexdataError):
    """An export cannot be written (names the folder and the reason)."""


def task_string(task: str, object_id: str, articulation_joint: str) -> str:
    """The LeRobot task (language instruction) of a demonstration."""
    if task == "lift":
        return f"lift the {object_id}"
    if task == "articulation":
        return f"open the {articulation_joint} of {object_id}"
    raise ValueError(f"unknown task {task!r}")


# --------------------------------------------------------------------------------------------
# statistics (LeRobot's compute_episode_stats / aggregate_stats, vectorised over episodes)


def episode_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Statistics of one feature per episode, as LeRobot computes them for an episode.

    ``x`` is ``(E, T, D)``: E episodes of T frames (a scalar feature has D = 1). Returns ``min``,
    ``max`` (dtype of ``x``), ``mean``, ``std`` (float64, population std), ``count`` (int64, T) and
    the quantiles ``q01`` ... ``q99``, each ``(E, D)`` (``count`` ``(E, 1)``). Quantiles follow
    LeRobot's histogram estimate (5000 bins over the episode's [min, max], linear inside the bin);
    an episode of one frame gets its mean as every quantile, as LeRobot does.
    """
    n_ep, n_frames, _ = x.shape
    out: dict[str, np.ndarray] = {
        "min": x.min(axis=1), "max": x.max(axis=1),
        "mean": x.mean(axis=1, dtype=np.float64), "std": x.std(axis=1, dtype=np.float64),
        "count": np.full((n_ep, 1), n_frames, dtype=np.int64),
    }
    qkeys = STAT_KEYS[5:]
    if n_frames < 2:
        out.update({k: out["mean"].copy() for k in qkeys})
        return out
    lo = out["min"].astype(np.float64) - 1e-10
    hi = out["max"].astype(np.float64) + 1e-10
    width = (hi - lo) / QUANTILE_BINS  # (E, D)
    ok = width > 0
    safe = np.where(ok, width, 1.0)
    s = np.sort(x, axis=1).astype(np.float64)
    bins = np.clip(np.floor((s - lo[:, None]) / safe[:, None]), 0, QUANTILE_BINS - 1)  # (E, T, D), sorted on T
    for key, q in zip(qkeys, QUANTILES):
        target = q * n_frames
        k = min(max(int(np.ceil(target)), 1), n_frames)  # the first bin whose cumulative count >= target holds
        b = bins[:, k - 1, :]  # the k-th smallest value
        before = (bins < b[:, None]).sum(axis=1)
        inside = (bins == b[:, None]).sum(axis=1)
        value = lo + b * width + (target - before) / inside * width
        out[key] = np.where(~ok, out["min"], np.where(b == 0, lo, value))
    return out


def aggregate_stats(stats: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """LeRobot's ``aggregate_feature_stats`` over the leading axis (episodes or batches): min of the
    minima, max of the maxima, count-weighted mean, the parallel-algorithm variance, summed count,
    count-weighted quantiles. Inputs ``(M, D)`` (count ``(M, 1)``), outputs ``(D,)`` (count ``(1,)``)."""
    counts = stats["count"]
    total = counts.sum(axis=0)
    mean = (stats["mean"] * counts).sum(axis=0) / total
    var = ((stats["std"] ** 2 + (stats["mean"] - mean) ** 2) * counts).sum(axis=0) / total
    out = {"min": stats["min"].min(axis=0), "max": stats["max"].max(axis=0), "mean": mean, "std": np.sqrt(var),
           "count": total}
    for key in STAT_KEYS[5:]:
        out[key] = (stats[key] * counts).sum(axis=0) / total
    return out


def _stack(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([p[k] for p in parts]) for k in parts[0]}


# --------------------------------------------------------------------------------------------
# files rolled over at a size limit (LeRobot's chunk/file indices)


class _Placer:
    """Assigns consecutive items to ``(chunk_index, file_index)``: a new file when the next item
    would bring the current one to the size limit (as LeRobot's writers decide), a new chunk after
    ``chunks_size`` files. Sizes are estimates of the uncompressed bytes, so the choice is the same
    on every run."""
    def __init__(self, max_bytes: float, chunks_size: int):
        self.max_bytes, self.chunks_size = max_bytes, chunks_size
        self.chunk = self.file = 0
        self.size = 0.0

    def place(self, nbytes: float) -> tuple[int, int]:
        if self.size > 0 and self.size + nbytes >= self.max_bytes:
            self.chunk, self.file = (self.chunk + 1, 0) if self.file == self.chunks_size - 1 else \
                (self.chunk, self.file + 1)
            self.size = 0.0
        self.size += nbytes
        return self.chunk, self.file


class _Files:
    """Parquet files ``root / template``: one open at a time; each ``write`` is one row group, or
    rows are regrouped into ``rows_per_group`` (snappy compression, like LeRobot's writers)."""
    def __init__(self, root: Path, template: str, schema: pa.Schema, dictionary: Sequence[str],
                 rows_per_group: int | None = None):
        self.root, self.template, self.schema, self.rows_per_group = root, template, schema, rows_per_group
        self.dictionary = list(dictionary)  # dictionary-encoded columns (floats stay plain: smaller, and
        # the file sizes stay close to the uncompressed estimate the roll-over uses)
        self.loc: tuple[int, int] | None = None
        self.writer: pq.ParquetWriter | None = None
        self.pending: list[pa.Table] = []
        self.paths: list[Path] = []

    def write(self, loc: tuple[int, int], table: pa.Table) -> None:
        if loc != self.loc:
            self.close()
            path = self.root / self.template.format(chunk_index=loc[0], file_index=loc[1])
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, self.schema, compression="snappy", use_dictionary=self.dictionary,
                                           write_statistics=True)
            self.loc = loc
            self.paths.append(path)
        if self.rows_per_group is None:
            self.writer.write_table(table)
            return
        self.pending.append(table)
        self._flush(final=False)

    def _flush(self, final: bool) -> None:
        if not self.pending:
            return
        rows = pa.concat_tables(self.pending)
        n = rows.num_rows if final else rows.num_rows - rows.num_rows % self.rows_per_group
        for start in range(0, n, self.rows_per_group):
            self.writer.write_table(rows.slice(start, min(self.rows_per_group, n - start)))
        self.pending = [rows.slice(n)] if n < rows.num_rows else []

    def close(self) -> None:
        if self.writer is not None:
            self._flush(final=True)
            self.writer.close()
        self.writer, self.loc = None, None


# --------------------------------------------------------------------------------------------
# reading the release


def _release_hands(release: Path, tasks: Sequence[str]) -> dict[str, list[Path]]:
    """hand -> its data files of the selected tasks, in path order (= demo_id order)."""
    out: dict[str, list[Path]] = {}
    for task in sorted(tasks):
        for f in sorted((release / "data" / task).glob("*/part-*.parquet")):
            out.setdefault(f.parent.name, []).append(f)
    return {h: sorted(fs) for h, fs in sorted(out.items())}


def _check_release(release: Path, verify: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    if not release.is_dir():
        raise ReleaseError(f"{release}: no such release folder")
    info = release_info(release)
    manifest = release_manifest(release)
    check_format_version(info.get("format_version"), str(release / "meta" / "info.json"))
    if verify:
        problems = verify_release(release)
        if problems:
            more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
            raise ReleaseError(f"{release}: the release does not verify: " + "; ".join(problems[:5]) + more)
    return info, manifest


def _layout(files: list[Path], hand: str) -> dict[str, Any]:
    """Frame names, frame rate and episode count of one hand's files; checks that every file has
    the columns, the hand's frame names (one width for the hand) and rows sorted by demo_id."""
    names: list[str] | None = None
    names_from: Path | None = None
    rates: set[float] = set()
    counts: dict[str, int] = {}
    last_id: str | None = None
    labelled: set[bool] = set()
    for f in files:
        try:
            pf = pq.ParquetFile(f)
        except Exception as exc:  # noqa: BLE001 (pyarrow raises several types)
            raise ReleaseError(f"{f}: not a readable Parquet file ({exc})") from exc
        schema = pf.schema_arrow
        missing = [c for c in READ_COLUMNS if c not in schema.names]
        if missing:
            raise ReleaseError(f"{f}: not a release data file (missing columns {missing})")
        labelled.add(all(name in schema.names for name, _ in ENGINE_EXTRAS))
        if len(labelled) > 1:
            raise ReleaseError(f"{f}: some files of hand {hand} have the engine label columns and some do not")
        try:
            frame_names = json.loads((schema.metadata or {})[b"dexdata.frame_names"])[hand]
        except (KeyError, json.JSONDecodeError) as exc:
            raise ReleaseError(f"{f}: no frame names for hand {hand} in the metadata dexdata.frame_names") from exc
        _, _, num_dof = trajectory_layout(schema, str(f))
        if num_dof != len(frame_names):
            raise ReleaseError(f"{f}: {len(frame_names)} frame names for {num_dof} values per frame")
        if names is None:
            names, names_from = frame_names, f
        elif frame_names != names:
            raise ReleaseError(f"{f}: frame names of hand {hand} differ from those of {names_from}")
        t = pf.read(columns=["demo_id", "hand", "control_hz"])
        if set(t.column("hand").to_pylist()) - {hand}:
            raise ReleaseError(f"{f}: rows of another hand in the folder of hand {hand}")
        ids = t.column("demo_id").to_pylist()
        for a, b in zip([last_id] + ids[:-1], ids):
            if a is not None and not a < b:
                raise ReleaseError(f"{f}: rows not sorted by unique demo_id ({a!r} then {b!r})")
        last_id = ids[-1] if ids else last_id
        rates |= set(t.column("control_hz").to_pylist())
        counts[f.parent.parent.name] = counts.get(f.parent.parent.name, 0) + t.num_rows
    if len(rates) > 1:
        raise ReleaseError(f"{files[0].parent}: several frame rates {sorted(rates)} for hand {hand}")
    rate = rates.pop() if rates else None
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ReleaseError(f"{files[0].parent}: control_hz {rate} is not a positive frame rate")
    return {"frame_names": names or [], "control_hz": rate, "counts": counts, "episodes": sum(counts.values()),
            "engine_labels": labelled == {True}}


def _batches(files: list[Path], extra: Sequence[str] = ()) -> Iterator[tuple[Path, pa.RecordBatch]]:
    for f in files:
        pf = pq.ParquetFile(f)
        traj, _, _ = trajectory_layout(pf.schema_arrow, str(f))
        for batch in pf.iter_batches(batch_size=READ_BATCH, columns=READ_COLUMNS + [traj] + list(extra)):
            if batch.num_rows:
                yield f, batch


# --------------------------------------------------------------------------------------------
# writing one hand


def _fps(control_hz: float) -> int | float:
    return int(control_hz) if float(control_hz).is_integer() else float(control_hz)


def _features(frame_names: list[str], fps: int | float) -> dict[str, dict[str, Any]]:
    vec = {"dtype": "float32", "shape": [len(frame_names)], "names": list(frame_names), "fps": fps}
    out = {STATE: dict(vec), ACTION: dict(vec, names=list(frame_names))}
    for name, dtype in DEFAULT_FEATURES.items():
        out[name] = {"dtype": dtype, "shape": [1], "names": None, "fps": fps}
    return out


def _data_schema(width: int) -> pa.Schema:
    vec = pa.list_(pa.float32(), width)
    return pa.schema([(STATE, vec), (ACTION, vec)] + [(n, getattr(pa, d)()) for n, d in DEFAULT_FEATURES.items()])


def _stat_type(feature: str, key: str) -> pa.DataType:
    if key == "count" or (key in ("min", "max") and DEFAULT_FEATURES.get(feature) == "int64"):
        return pa.list_(pa.int64())
    return pa.list_(pa.float64())


def _episodes_schema(features: list[str], engine_labels: bool = False) -> pa.Schema:
    fields = [("episode_index", pa.int64()), ("tasks", pa.list_(pa.string())), ("length", pa.int64()),
              ("data/chunk_index", pa.int64()), ("data/file_index", pa.int64()),
              ("dataset_from_index", pa.int64()), ("dataset_to_index", pa.int64())]
    fields += [(f"stats/{f}/{k}", _stat_type(f, k)) for f in features for k in STAT_KEYS]
    fields += [("meta/episodes/chunk_index", pa.int64()), ("meta/episodes/file_index", pa.int64())]
    return pa.schema(fields + EPISODE_EXTRAS + (ENGINE_EXTRAS if engine_labels else []))


def _list_column(values: np.ndarray, type_: pa.DataType) -> pa.Array:
    """(E, D) -> E variable-size lists of D values (the type LeRobot's episodes table has)."""
    flat = pa.array(values.reshape(-1), type=type_.value_type)
    offsets = pa.array(np.arange(values.shape[0] + 1, dtype=np.int32) * values.shape[1], type=pa.int32())
    return pa.ListArray.from_arrays(offsets, flat, type=type_)


def _frame_columns(traj: np.ndarray, first_episode: int, first_index: int, task_idx: np.ndarray,
                   fps: int | float) -> dict[str, np.ndarray]:
    """Every feature of a batch of equal-length episodes, ``(E, T, D)`` each (scalars D = 1):
    state = frame t, action = frame t + 1 (the last frame repeats), timestamp = frame_index / fps."""
    n, length, _ = traj.shape
    frame = np.arange(length, dtype=np.int64)
    episode = np.arange(first_episode, first_episode + n, dtype=np.int64)
    return {
        STATE: traj,
        ACTION: np.concatenate([traj[:, 1:], traj[:, -1:]], axis=1),
        "timestamp": np.broadcast_to((frame / fps).astype(np.float32), (n, length))[..., None],
        "frame_index": np.broadcast_to(frame, (n, length))[..., None],
        "episode_index": np.broadcast_to(episode[:, None], (n, length))[..., None],
        "index": (first_index + np.arange(n * length, dtype=np.int64)).reshape(n, length, 1),
        "task_index": np.broadcast_to(task_idx[:, None], (n, length))[..., None],
    }


def _data_table(cols: dict[str, np.ndarray], schema: pa.Schema) -> pa.Table:
    """The frames of :func:`_frame_columns` as rows (episode after episode)."""
    arrays = []
    for field in schema:
        v = np.ascontiguousarray(cols[field.name])
        flat = pa.array(v.reshape(-1), type=pa.float32() if pa.types.is_fixed_size_list(field.type) else field.type)
        arrays.append(pa.FixedSizeListArray.from_arrays(flat, field.type.list_size)
                      if pa.types.is_fixed_size_list(field.type) else flat)
    return pa.Table.from_arrays(arrays, schema=schema)


def _runs(locs: list[tuple[int, int]]) -> Iterator[tuple[tuple[int, int], int, int]]:
    """Consecutive runs of one location: ``(loc, start, stop)``."""
    start = 0
    for i in range(1, len(locs) + 1):
        if i == len(locs) or locs[i] != locs[start]:
            yield locs[start], start, i
            start = i


def _export_hand(hand: str, files: list[Path], layout: dict[str, Any], root: Path, chunks_size: int,
                 data_files_size_in_mb: float) -> dict[str, Any]:
    """Write one hand's LeRobot dataset under ``root`` (data, episodes, info, stats, tasks)."""
    names = layout["frame_names"]
    width = len(names)
    fps = _fps(layout["control_hz"])
    features = _features(names, fps)
    extras = ENGINE_EXTRAS if layout.get("engine_labels") else []
    data_schema, ep_schema = _data_schema(width), _episodes_schema(list(features), bool(extras))
    data_files = _Files(root, DATA_PATH, data_schema, ["frame_index", "episode_index", "task_index"])
    ep_files = _Files(root, EPISODES_PATH, ep_schema, ["object_id", "articulation_joint", "split", "source"],
                      rows_per_group=EPISODES_PER_GROUP)
    max_bytes = data_files_size_in_mb * 1024 ** 2
    data_place, ep_place = _Placer(max_bytes, chunks_size), _Placer(max_bytes, chunks_size)
    frame_bytes = 8 * width + 4 + 8 * 4  # uncompressed bytes of a data row
    ep_bytes = 8 * (8 + 3 + len(features) * len(STAT_KEYS) * width) + 2 * 64  # of an episodes row, + strings
    ep_bytes += 64 * len(extras)  # the engine labels (a few engines per list)
    tasks: dict[str, int] = {}
    batch_stats: list[dict[str, dict[str, np.ndarray]]] = []
    n_episodes = n_frames = 0
    try:
        for f, batch in _batches(files, [name for name, _ in extras]):
            traj = trajectory_frames(batch)  # (E, T, D), either layout
            n, length, _ = traj.shape
            finite = np.isfinite(traj).all(axis=(1, 2))
            if not finite.all():
                bad = batch.column("demo_id")[int(np.nonzero(~finite)[0][0])]
                raise ReleaseError(f"{f}: the trajectory of {bad} has non-finite values")
            rows = batch.select(["task", "object_id", "articulation_joint", "demo_id", "split", "source"]).to_pylist()
            ep_tasks = [task_string(r["task"], r["object_id"], r["articulation_joint"]) for r in rows]
            task_idx = np.array([tasks.setdefault(t, len(tasks)) for t in ep_tasks], dtype=np.int64)
            cols = _frame_columns(traj, n_episodes, n_frames, task_idx, fps)
            stats = {k: episode_stats(v) for k, v in cols.items()}
            batch_stats.append({k: aggregate_stats(v) for k, v in stats.items()})

            table = _data_table(cols, data_schema)
            locs = [data_place.place(length * frame_bytes) for _ in range(n)]
            for i, loc in enumerate(locs):  # one row group per episode, as LeRobot writes them
                data_files.write(loc, table.slice(i * length, length))

            ep_locs = [ep_place.place(ep_bytes + sum(len(v) for k, v in r.items() if k != "task")) for r in rows]
            first = n_frames + np.arange(n, dtype=np.int64) * length
            ep_cols: dict[str, Any] = {
                "episode_index": cols["episode_index"][:, 0, 0], "tasks": [[t] for t in ep_tasks],
                "length": np.full(n, length, dtype=np.int64),
                "data/chunk_index": np.array([c for c, _ in locs], dtype=np.int64),
                "data/file_index": np.array([i for _, i in locs], dtype=np.int64),
                "dataset_from_index": first, "dataset_to_index": first + length,
                **{f"stats/{feat}/{key}": _list_column(st[key], _stat_type(feat, key))
                   for feat, st in stats.items() for key in STAT_KEYS},
                "meta/episodes/chunk_index": np.array([c for c, _ in ep_locs], dtype=np.int64),
                "meta/episodes/file_index": np.array([i for _, i in ep_locs], dtype=np.int64),
                **{name: batch.column(name) for name, _ in EPISODE_EXTRAS + extras},
            }
            ep_table = pa.Table.from_pydict(ep_cols, schema=ep_schema)
            for loc, a, b in _runs(ep_locs):
                ep_files.write(loc, ep_table.slice(a, b - a))
            n_episodes += n
            n_frames += n * length
    finally:
        data_files.close()
        ep_files.close()

    total = {k: aggregate_stats(_stack([b[k] for b in batch_stats])) for k in features}
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": hand,
        "total_episodes": n_episodes, "total_frames": n_frames, "total_tasks": len(tasks),
        "chunks_size": chunks_size, "data_files_size_in_mb": data_files_size_in_mb,
        "video_files_size_in_mb": DEFAULT_VIDEO_FILE_SIZE_IN_MB, "fps": fps,
        "splits": {"train": f"0:{n_episodes}"},
        "data_path": DATA_PATH, "video_path": None, "features": features,
    }
    _write_json(root / INFO_PATH, info)
    _write_json(root / STATS_PATH, {k: {s: v.tolist() for s, v in st.items()} for k, st in total.items()})
    _write_tasks(root / TASKS_PATH, list(tasks))
    return {"path": root, "episodes": n_episodes, "frames": n_frames, "tasks": len(tasks), "fps": fps,
            "state_names": names, "by_task": layout["counts"],
            "data_files": [p.relative_to(root).as_posix() for p in data_files.paths],
            "episodes_files": [p.relative_to(root).as_posix() for p in ep_files.paths]}


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=4, ensure_ascii=False) + "\n")


def _write_tasks(path: Path, tasks: list[str]) -> None:
    """meta/tasks.parquet as LeRobot writes it: a pandas frame with column task_index and the task
    strings as its index (named "task"), so ``pandas.read_parquet`` restores the index."""
    import pandas as pd

    frame = pd.DataFrame({"task_index": np.arange(len(tasks), dtype=np.int64)},
                         index=pd.Index(tasks, name="task", dtype=object))
    schema = pa.schema([("task_index", pa.int64()), ("task", pa.string())])
    table = pa.Table.from_pandas(frame, schema=schema, preserve_index=True)
    pq.write_table(table, path, compression="snappy")


def _yaml_str(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)  # a JSON string is a YAML double-quoted scalar


def _dataset_card(hand: str, summary: dict[str, Any], release_meta: dict[str, Any]) -> str:
    """README.md: the hand's licence terms (the generated data's and the hand model's, the
    strictest applies; from the release manifest) and the release's citation, in the front matter
    (``license``, ``dataset_info``) and in the text."""
    parts = licence_parts(release_meta["licences"], release_meta["object_sources"], [hand])
    hf, sentence = overall(parts)
    terms = licence_text(parts)
    description = (f"LeRobot dataset ({CODEBASE_VERSION}) of hand {hand}, exported by dexdata from the release "
                   f"{release_meta['name']} {release_meta['version']}.")
    lines = ["---", f"license: {hf}", *([f"license_name: {release_meta['name']}-{hand}-terms",
                                        "license_link: README.md"] if hf == "other" else []),
             "task_categories:", "- robotics", "tags:", "- LeRobot", "- dexdata", "- dexterous-manipulation",
             "configs:", "- config_name: default", "  data_files: data/*/*.parquet", "dataset_info:",
             "- config_name: default", f"  description: {_yaml_str(description)}",
             f"  citation: {_yaml_str(release_meta['citation'])}", f"  license: {_yaml_str(terms)}", "---", "",
             f"# {release_meta['name']} {release_meta['version']}: {hand}", "",
             f"LeRobot dataset ({CODEBASE_VERSION}) exported by dexdata from the release {release_meta['name']} "
             f"{release_meta['version']} (content sha256 {release_meta['content_sha256']}): "
             f"{summary['episodes']} episodes, {summary['frames']} frames at {summary['fps']} Hz, "
             f"{summary['tasks']} tasks, hand {hand}.", "",
             "`observation.state` is frame t of the release trajectory (joint targets: root x, y, z, a, b, c, then "
             "the actuated joints; names in `meta/info.json`), `action` is frame t + 1 (the last frame repeats). "
             "The release's `demo_id`, `object_id` and `split` are columns of `meta/episodes/`.", "",
             "## Licence", "", sentence, "", "| part | licence (as stated) | terms |", "|---|---|---|",
             *[f"| {n} | {t.text.replace('|', '/')} | {t.summary} |" for n, t in parts.items()], "",
             "## Citation", "", "```bibtex", release_meta["citation"], "```", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# the export


def _is_one_export(path: Path) -> bool:
    """A LeRobot dataset this exporter wrote: its provenance file names the exporter, and it is not
    a dexdata release (which also has meta/info.json, but a meta/manifest.json too)."""
    if (path / "meta" / "manifest.json").exists():
        return False
    try:
        meta = json.loads((path / PROVENANCE_PATH).read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return isinstance(meta, dict) and meta.get("exporter") == "dexdata.export.lerobot"


def _is_export(path: Path) -> bool:
    """An empty folder, a LeRobot dataset written by this exporter, or a folder of them (what an
    export writes): the only folders ``overwrite`` may replace."""
    children = [c for c in path.iterdir() if not c.name.startswith(".")]
    if not children or _is_one_export(path):
        return True
    return all(c.is_dir() and _is_one_export(c) for c in children)


def export_lerobot(release: str | Path, out: str | Path, hand: str | None = None, overwrite: bool = False,
                   tasks: Sequence[str] | None = None, verify: bool = True, chunks_size: int = DEFAULT_CHUNK_SIZE,
                   data_files_size_in_mb: float = DEFAULT_DATA_FILE_SIZE_IN_MB) -> dict[str, Any]:
    """Export the release folder ``release`` (``<root>/<name>/<version>``) as LeRobot datasets.

    ``hand`` given: ``out`` is that hand's LeRobot dataset; ``hand`` None: ``out/<hand>/`` for every
    hand of the release. ``tasks`` selects release tasks (default both, ``lift`` and
    ``articulation``). The release is verified first (``verify``: checksums and schema); the output
    is built in a temporary sibling of ``out`` and renamed into place; an existing non-empty ``out``
    is an error unless ``overwrite`` (and then only if it holds a previous export).

    Returns a summary: ``{"release", "out", "codebase_version", "datasets": {hand: {"path",
    "episodes", "frames", "tasks", "fps", ...}}, "skipped": [hands without demonstrations]}``.
    """
    release, out = Path(release), Path(out)
    tasks = tuple(sorted(TASKS if tasks is None else set(tasks)))
    unknown = sorted(set(tasks) - set(TASKS))
    if unknown or not tasks:
        raise ExportError(f"tasks {unknown or '(none)'}: choose from {list(TASKS)}")
    if chunks_size < 1 or not data_files_size_in_mb > 0:
        raise ExportError(f"chunks_size {chunks_size} and data_files_size_in_mb {data_files_size_in_mb} "
                          "must be positive")
    info, manifest = _check_release(release, verify)
    rel, dst = release.resolve(), out.resolve()
    if dst == rel or rel in dst.parents or dst in rel.parents:
        raise ExportError(f"{out}: the output folder must be outside the release {release} (and not contain it)")
    if out.exists():
        if not out.is_dir():
            raise ExportError(f"{out}: exists and is not a folder")
        if any(out.iterdir()):
            if not overwrite:
                raise ExportError(f"{out}: exists and is not empty; pass --overwrite (overwrite=True) to replace it")
            if not _is_export(out):
                raise ExportError(f"{out}: exists and does not hold a LeRobot export; refusing to replace it")

    hands = _release_hands(release, tasks)
    if hand is not None:
        if hand not in hands:
            raise ReleaseError(f"{release}: no data files for hand {hand} and tasks {list(tasks)} "
                               f"(hands: {sorted(hands) or 'none'})")
        hands = {hand: hands[hand]}
    if not hands:
        raise ReleaseError(f"{release}: no data files for tasks {list(tasks)} (data/<task>/<hand>/part-*.parquet)")
    layouts = {h: _layout(fs, h) for h, fs in hands.items()}
    skipped = sorted(h for h, lay in layouts.items() if lay["episodes"] == 0)
    if hand is not None and skipped:
        raise ReleaseError(f"{release}: hand {hand} has no demonstrations for tasks {list(tasks)}")
    if len(skipped) == len(layouts):
        raise ReleaseError(f"{release}: no demonstrations for tasks {list(tasks)}")
    for h in skipped:
        log.warning("%s: hand %s has no demonstrations, not exported", release, h)

    release_meta = {"name": info.get("name"), "version": info.get("version"),
                    "format_version": info.get("format_version"), "content_sha256": manifest.get("content_sha256")}
    # a release written before the manifest recorded licences: no licence known for its hands
    card_meta = {**release_meta, "licences": manifest.get("licences", {}).get("hands", {}),
                 "object_sources": manifest.get("config", {}).get("objects", {}).get("sources", []),
                 "citation": manifest.get("citation") or citation(str(info.get("name")), str(info.get("version")),
                                                                  None, content_sha256=manifest.get("content_sha256"))}
    datasets: dict[str, dict[str, Any]] = {}
    with atomic_dir(out) as tmp:
        for h in sorted(set(hands) - set(skipped)):
            root = tmp if hand is not None else tmp / h
            summary = _export_hand(h, hands[h], layouts[h], root, chunks_size, data_files_size_in_mb)
            _write_json(root / PROVENANCE_PATH, {
                "exporter": "dexdata.export.lerobot", "export_format_version": EXPORT_FORMAT_VERSION,
                "dexdata_version": __version__, "codebase_version": CODEBASE_VERSION, "release": release_meta,
                "hand": h, "tasks": list(tasks), "episodes_by_task": summary["by_task"],
                "episode_order": "sorted by the release's demo_id (episode_index 0, 1, ...)",
                "observation.state": "trajectory frame t (joint targets: root x, y, z, a, b, c, then actuated joints)",
                "action": "trajectory frame t + 1; the last frame repeats",
                "timestamp": "frame_index / fps, fps = the release's control_hz",
            })
            (root / CARD_PATH).write_text(_dataset_card(h, summary, card_meta))
            summary["path"] = str(out if hand is not None else out / h)
            datasets[h] = summary
        for p in [tmp, *tmp.rglob("*")]:  # mkdtemp makes 0700: the export is world-readable like a release
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
    for h, s in datasets.items():
        log.info("%s: LeRobot %s, %d episodes, %d frames, %d tasks", s["path"], CODEBASE_VERSION, s["episodes"],
                 s["frames"], s["tasks"])
    return {"release": str(release), "out": str(out), "codebase_version": CODEBASE_VERSION, "datasets": datasets,
            "skipped": skipped}
