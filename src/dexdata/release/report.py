"""A release's ``report.html``: one self-contained page (inline CSS, figures as base64 PNG drawn
with matplotlib's Agg canvas, no JavaScript, no external resources); docs/release.md, "report.html".

Sections: counts per task/hand, split and round; per hand, counts per object and round; the engine
rounds (the generate summary: success rate, dataset size, joint entropy per round); key-pose joint
histograms per hand; diversity against the previous published version of the same release name
(:func:`previous_release`), defined in :func:`diversity`; grasp pictures (rendered key poses per
hand, successes and failures: :mod:`dexdata.release.pictures`, from the work folder's meshes).

The page is a function of its inputs alone: no timestamps, no paths (the release may still sit in
its temporary folder), sorted keys, PNGs without matplotlib's ``Software`` chunk. The same inputs
give the same bytes.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from dexdata.errors import ReleaseError
from dexdata.io import atomic_path
from dexdata.metrics.entropy import COARSE_BINS, joint_entropy
from dexdata.release.pictures import key_pose_grid

READ_COLUMNS = ("demo_id", "object_id", "split", "round", "key_joint_pos_rad")
ROUND_COLUMNS = ("hand", "round", "size", "new", "proposals", "proposals_kept", "rollouts", "success_rate",
                 "h_mean", "h_std", "h_mean_100", "h_std_100")
HIST_BINS = 30                  # bins of the key-pose joint histograms
DIVERSITY_BINS = COARSE_BINS    # bins of the diversity entropy (100, over the common range)
# nearest-neighbour distances in 20+ joint dimensions cost ~n^2: at most this many poses per side,
# a fixed-seed subsample (the same release gives the same numbers)
NN_MAX_POSES = 20_000


def _subsample(q: np.ndarray, limit: int = NN_MAX_POSES) -> np.ndarray:
    if len(q) <= limit:
        return q
    keep = np.sort(np.random.default_rng(0).choice(len(q), limit, replace=False))
    return q[keep]
DPI = 72
PANEL_COLS = 6                  # joint panels per row

_VERSION_DIR = re.compile(r"^(\d+)\.(\d+)\.(\d+)$")
_VERSION_ARG = re.compile(r"^(\d+)\.(\d+)\.(\d+)(?:[-+][0-9A-Za-z.-]+)?$")

CSS = """
body{font-family:sans-serif;font-size:14px;margin:1.5em auto;max-width:1100px;color:#222}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.8em}
h3{font-size:1.05em}
table{border-collapse:collapse;margin:.6em 0}th,td{border:1px solid #ccc;padding:.2em .5em}
th{background:#f0f0f0}td.n{text-align:right;font-variant-numeric:tabular-nums}
img{max-width:100%;display:block;margin:.6em 0}p.note{color:#555}p.warn{color:#a00}
code{background:#f4f4f4;padding:0 .2em}
""".strip()


@dataclass(frozen=True)
class KeyPoses:
    """The rows of one task/hand of a release that the report reads."""
    task: str
    hand: str
    joint_names: tuple[str, ...]
    demo_id: tuple[str, ...]
    object_id: tuple[str, ...]
    split: tuple[str, ...]
    round: tuple[int, ...]
    q: np.ndarray  # (M, J) key-pose joint positions [rad]

    @property
    def num_rows(self) -> int:
        return len(self.demo_id)


def _version_key(version: str, pattern: re.Pattern) -> tuple[int, int, int] | None:
    m = pattern.match(version)
    return (int(m.group(1)), int(m.group(2)), int(m.group(3))) if m else None


def previous_release(root: Path, name: str, version: str) -> Path | None:
    """The highest published version below ``version`` under ``<root>/<name>/``: a folder named
    MAJOR.MINOR.PATCH (compared as integers) holding ``meta/info.json``; temporary folders (a leading
    ".") and other names are ignored. A pre-release or build suffix of ``version`` is compared by its
    MAJOR.MINOR.PATCH (``0.2.0-rc1`` finds ``0.1.x``). None when there is none."""
    key = _version_key(version, _VERSION_ARG)
    if key is None:
        raise ReleaseError(f"release version {version!r} is not MAJOR.MINOR.PATCH")
    base = Path(root) / name
    if not base.is_dir():
        return None
    best: tuple[tuple[int, int, int], Path] | None = None
    for d in base.iterdir():
        k = None if d.name.startswith(".") else _version_key(d.name, _VERSION_DIR)
        if k is None or k >= key or not d.is_dir() or not (d / "meta" / "info.json").is_file():
            continue
        if best is None or k > best[0]:
            best = (k, d)
    return None if best is None else best[1]


def _joint_names(schema: pa.Schema, hand: str) -> tuple[str, ...] | None:
    raw = (schema.metadata or {}).get(b"dexdata.joint_names")
    if raw is None:
        return None
    names = json.loads(raw).get(hand)
    return None if names is None else tuple(names)


def read_key_poses(release_dir: Path) -> dict[tuple[str, str], KeyPoses]:
    """``(task, hand) -> KeyPoses`` of every ``data/<task>/<hand>/part-*.parquet`` folder (sorted;
    a folder whose parts hold no rows gives an empty KeyPoses). Joint names come from the files'
    ``dexdata.joint_names`` metadata (``joint_<j>`` where it is missing)."""
    out: dict[tuple[str, str], KeyPoses] = {}
    data = Path(release_dir) / "data"
    for folder in sorted({f.parent for f in data.glob("*/*/part-*.parquet")}):
        task, hand = folder.parent.name, folder.name
        files = sorted(folder.glob("part-*.parquet"))
        names: tuple[str, ...] | None = None
        tables = []
        for f in files:
            n = _joint_names(pq.read_schema(f), hand)
            if names is not None and n is not None and n != names:
                raise ReleaseError(f"{f}: joint names differ from {files[0].name}'s")
            names = names if names is not None else n
            tables.append(pq.read_table(f, columns=list(READ_COLUMNS)))
        t = pa.concat_tables(tables)
        col = t.column("key_joint_pos_rad").combine_chunks()
        if col.null_count:
            raise ReleaseError(f"{folder}: key_joint_pos_rad has null rows")
        lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
        if names is None:
            names = tuple(f"joint_{j}" for j in range(int(lengths[0]) if len(lengths) else 0))
        if (lengths != len(names)).any():
            raise ReleaseError(f"{folder}: a key_joint_pos_rad is not {len(names)} values long")
        q = col.flatten().to_numpy(zero_copy_only=False).astype(np.float64).reshape(t.num_rows, len(names))
        out[(task, hand)] = KeyPoses(task, hand, names, tuple(t.column("demo_id").to_pylist()),
                                     tuple(t.column("object_id").to_pylist()), tuple(t.column("split").to_pylist()),
                                     tuple(int(r) for r in t.column("round").to_pylist()), q)
    return out


# ---------------------------------------------------------------------------------------------
# diversity


def _finite_rows(q: np.ndarray) -> np.ndarray:
    return q[np.isfinite(q).all(axis=1)] if len(q) else q


def diversity(current: KeyPoses | None, previous: KeyPoses | None, bins: int = DIVERSITY_BINS) -> dict[str, Any]:
    """Diversity of one task/hand's key poses, current release against the previous one.

    - ``before`` / ``after``: rows in the previous / current release; ``new``: current rows whose
      ``demo_id`` the previous release lacks; ``removed``: previous rows the current one lacks.
    - Common range per joint j: [min, max] of the key poses of *both* releases (the release stores
      no joint limits; one range for both makes the two entropies comparable).
    - ``h_mean_before`` / ``h_mean_after``: per joint, the values binned into ``bins`` equal bins
      over the common range, entropy in nats (:func:`dexdata.metrics.entropy.joint_entropy`),
      averaged over joints; at most log(bins) (4.61 nats for 100 bins).
    - ``nn_new_to_previous_rad``: mean over the new rows of the Euclidean distance [rad], over all
      actuated joints, to the nearest key pose of the previous release.
    - ``nn_within_previous_rad``: mean over the previous rows of the distance to their nearest
      *other* previous row: the scale to read the former against (new poses much farther from the
      previous set than its own spacing lie outside it).

    A measure that is undefined (no rows on a side, fewer than two previous rows, joint names that
    differ between the releases) is None. Rows with a non-finite joint value are left out of the
    measures (not of the counts).
    """
    from scipy.spatial import cKDTree

    prev_ids = set(previous.demo_id) if previous else set()
    cur_ids = set(current.demo_id) if current else set()
    out: dict[str, Any] = {
        "before": previous.num_rows if previous else 0, "after": current.num_rows if current else 0,
        "new": len(cur_ids - prev_ids), "removed": len(prev_ids - cur_ids), "joints": 0,
        "h_mean_before": None, "h_mean_after": None, "nn_new_to_previous_rad": None,
        "nn_within_previous_rad": None, "note": "",
    }
    if current is not None and previous is not None and current.joint_names != previous.joint_names:
        out["note"] = "joint names differ between the releases"
        return out
    names = (current or previous).joint_names
    out["joints"] = len(names)
    if not names:
        return out
    qa = _finite_rows(current.q) if current else np.zeros((0, len(names)))
    qb = _finite_rows(previous.q) if previous else np.zeros((0, len(names)))
    both = np.concatenate([qa, qb])
    if not len(both):
        return out
    lo, hi = both.min(axis=0), both.max(axis=0)

    def h_mean(q: np.ndarray) -> float | None:
        if not len(q):
            return None
        return float(np.mean([joint_entropy(q[:, j], lo[j], hi[j], bins) for j in range(len(names))]))

    out["h_mean_before"], out["h_mean_after"] = h_mean(qb), h_mean(qa)
    if len(qb):
        qb_nn = _subsample(qb)
        tree = cKDTree(qb_nn)
        q_new = np.zeros((0, len(names)))
        if current is not None:
            q_new = _finite_rows(current.q[np.array([d not in prev_ids for d in current.demo_id], bool)])
        if len(q_new):
            d, _ = tree.query(_subsample(q_new), k=1)
            out["nn_new_to_previous_rad"] = float(np.mean(d))
        if len(qb_nn) >= 2:
            d, _ = tree.query(qb_nn, k=2)
            out["nn_within_previous_rad"] = float(np.mean(d[:, 1]))
    return out


# ---------------------------------------------------------------------------------------------
# figures


def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _png_b64(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _grid(n: int, max_cols: int) -> tuple[int, int]:
    cols = min(max_cols, max(1, n))
    return max(1, math.ceil(n / cols)), cols


def _rounds_by_hand(rounds: Sequence[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in rounds:  # one panel per hand and task (the articulation rounds: "articulation/<hand>")
        task = r.get("task", "lift")
        out.setdefault(str(r.get("hand", "")) if task == "lift" else f"{task}/{r.get('hand', '')}", []).append(r)
    return {h: sorted(rs, key=lambda r: int(r.get("round", 0))) for h, rs in sorted(out.items())}


def _num(r: dict, key: str) -> float:
    v = r.get(key)
    return float("nan") if v is None else float(v)


def _per_hand_figure(rounds: Sequence[dict], title: str, draw) -> str:
    """One panel per hand (``draw(ax, hand, x, rows)``, x the rounds), 3 columns; base64 PNG."""
    by_hand = _rounds_by_hand(rounds)
    nrows, ncols = _grid(len(by_hand), 3)
    fig = _figure(3.6 * ncols, 2.6 * nrows + 0.4)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for i in range(nrows * ncols):
        ax = axes[i // ncols][i % ncols]
        if i >= len(by_hand):
            ax.set_visible(False)
            continue
        hand, rs = list(by_hand.items())[i]
        x = [int(r.get("round", 0)) for r in rs]
        draw(ax, x, rs)
        ax.set_xlabel("round", fontsize=8)
        ax.set_xticks(x)
        ax.tick_params(labelsize=7)
        ax.set_title(hand, fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _png_b64(fig)


def plot_rounds(rounds: Sequence[dict]) -> str:
    """Per hand: success rate (left axis) and dataset size (right axis) vs round; base64 PNG."""
    def draw(ax, x, rs):
        ax.plot(x, [_num(r, "success_rate") for r in rs], "o-", color="tab:blue", label="success rate")
        ax.set_ylim(0.0, 1.05)
        ax.set_ylabel("success rate", color="tab:blue", fontsize=8)
        ax2 = ax.twinx()
        ax2.plot(x, [_num(r, "size") for r in rs], "s--", color="tab:orange", label="dataset size")
        ax2.set_ylabel("dataset size", color="tab:orange", fontsize=8)
        ax2.set_ylim(bottom=0)
        ax2.tick_params(labelsize=7)

    return _per_hand_figure(rounds, "success rate (o, left) and dataset size (s, right) per round", draw)


def plot_entropy(rounds: Sequence[dict]) -> str:
    """Per hand: H mean (bars: H std) vs round, 10,000 and 100 bins; base64 PNG."""
    def draw(ax, x, rs):
        for col, std, lab in (("h_mean", "h_std", "10,000 bins"), ("h_mean_100", "h_std_100", "100 bins")):
            ax.errorbar(x, [_num(r, col) for r in rs], yerr=[_num(r, std) for r in rs], marker="o", capsize=3,
                        label=lab)
        ax.set_ylabel("joint entropy [nats]", fontsize=8)
        ax.legend(fontsize=7)

    return _per_hand_figure(rounds, "joint entropy of the round datasets (H mean, bars: H std)", draw)


def plot_joint_histograms(groups: Sequence[KeyPoses], title: str) -> str:
    """One panel per joint: histograms (``HIST_BINS`` bins over the values' range) of the key poses
    of each group (one task of one hand each, same joint names), overlaid; base64 PNG."""
    names = groups[0].joint_names
    nrows, ncols = _grid(len(names), PANEL_COLS)
    fig = _figure(2.2 * ncols, 1.7 * nrows + 0.5)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    qs = [(g.task, _finite_rows(g.q)) for g in groups]
    for j in range(nrows * ncols):
        ax = axes[j // ncols][j % ncols]
        if j >= len(names):
            ax.set_visible(False)
            continue
        v = np.concatenate([q[:, j] for _, q in qs])
        lo, hi = (float(v.min()), float(v.max())) if len(v) else (0.0, 0.0)
        if hi <= lo:
            lo, hi = lo - 0.05, hi + 0.05
        for task, q in qs:
            if len(q):
                ax.hist(q[:, j], bins=HIST_BINS, range=(lo, hi), histtype="step", linewidth=1.2,
                        label=f"{task} ({len(q)})")
        ax.set_title(names[j], fontsize=7)
        ax.tick_params(labelsize=6)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", fontsize=7, ncols=max(1, len(labels)), frameon=False)
    fig.suptitle(title, fontsize=10, x=0.02, ha="left")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.3 / (1.7 * nrows + 0.5)))
    return _png_b64(fig)


# ---------------------------------------------------------------------------------------------
# HTML


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _id(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", s)


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.{digits}f}"
    return str(v)


def _table(tid: str, header: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 4) -> str:
    """A table; numbers are right-aligned and formatted with ``digits`` decimals, None is '—'."""
    out = [f'<table id="{_e(tid)}">', "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
    for row in rows:
        cells = []
        for v in row:
            num = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            cells.append(f'<td class="n">{_e(_fmt(v, digits))}</td>' if num or v is None
                         else f"<td>{_e(_fmt(v, digits))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{b64}">'


def _counts(groups: dict[tuple[str, str], KeyPoses]) -> dict[str, Any]:
    return {"total": sum(g.num_rows for g in groups.values()),
            "by_task_hand": {f"{t}/{h}": g.num_rows for (t, h), g in sorted(groups.items())}}


def _section_counts(groups: dict[tuple[str, str], KeyPoses], info: dict) -> list[str]:
    splits = sorted({s for g in groups.values() for s in g.split})
    rnds = sorted({r for g in groups.values() for r in g.round})
    header = ["task", "hand", "demonstrations", *splits, *[f"round {r}" for r in rnds]]
    rows, totals = [], [0] * (1 + len(splits) + len(rnds))
    for (task, hand), g in sorted(groups.items()):
        vals = [g.num_rows, *[g.split.count(s) for s in splits], *[g.round.count(r) for r in rnds]]
        totals = [a + b for a, b in zip(totals, vals)]
        rows.append([task, hand, *vals])
    rows.append(["all", "", *totals])
    long_rows = []
    for (task, hand), g in sorted(groups.items()):
        combos: dict[tuple[str, int], int] = {}
        for s, r in zip(g.split, g.round):
            combos[(s, r)] = combos.get((s, r), 0) + 1
        long_rows += [[task, hand, s, r, n] for (s, r), n in sorted(combos.items())]
    out = ['<h2 id="counts-section">Demonstrations</h2>',
           "<p>Rows of <code>data/&lt;task&gt;/&lt;hand&gt;/part-*.parquet</code> per task and hand, split "
           "and round (round 0: seed optimisation).</p>",
           _table("counts", header, rows),
           "<h3>Per task, hand, split and round</h3>",
           _table("counts-split-round", ["task", "hand", "split", "round", "demonstrations"], long_rows)
           if long_rows else '<p class="note">No demonstrations.</p>']
    expected = (info.get("counts") or {}).get("by_task_hand")
    if expected is not None and expected != _counts(groups)["by_task_hand"]:
        out.append('<p class="warn">meta/info.json counts differ from the data files: '
                   f"{_e(json.dumps(expected, sort_keys=True))}</p>")
    return out


def _section_objects(groups: dict[tuple[str, str], KeyPoses]) -> list[str]:
    out = ['<h2 id="objects-section">Demonstrations per object and round</h2>',
           "<p>Per hand: rows per object (all tasks of the hand), one column per round.</p>"]
    hands = sorted({h for _, h in groups})
    if not hands:
        out.append('<p class="note">No data files.</p>')
    for hand in hands:
        gs = [g for (_, h), g in sorted(groups.items()) if h == hand]
        out.append(f'<h3 id="objects-{_e(_id(hand))}-title">{_e(hand)}</h3>')
        rnds = sorted({r for g in gs for r in g.round})
        counts: dict[tuple[str, str, str], dict[int, int]] = {}
        for g in gs:
            for o, s, r in zip(g.object_id, g.split, g.round):
                c = counts.setdefault((o, g.task, s), {})
                c[r] = c.get(r, 0) + 1
        if not counts:
            out.append('<p class="note">No demonstrations of this hand.</p>')
            continue
        rows = [[o, task, s, *[c.get(r, 0) for r in rnds], sum(c.values())]
                for (o, task, s), c in sorted(counts.items())]
        out.append(_table(f"objects-{_id(hand)}", ["object", "task", "split", *[f"round {r}" for r in rnds],
                                                     "total"], rows))
    return out


def _section_rounds(rounds: Sequence[dict]) -> tuple[list[str], int]:
    out = ['<h2 id="rounds-section">Engine rounds</h2>',
           "<p>The generate summary (docs/generate.md): per hand and round the dataset size, its new rows, "
           "proposals (made, kept by E_post), rollouts and the success rate of the round's rollouts, and the "
           "joint entropy H mean / H std of the round dataset over the joint limits (nats; 10,000 bins, "
           "which saturates at log(size) on small datasets, and 100 bins).</p>"]
    if not rounds:
        out.append('<p class="note" id="no-rounds">No engine rounds (no generate summary).</p>')
        return out, 0
    rows = [[r.get(k) for k in ROUND_COLUMNS]
            for r in sorted(rounds, key=lambda r: (str(r.get("hand", "")), int(r.get("round", 0))))]
    out += [_table("rounds", ROUND_COLUMNS, rows), _img(plot_rounds(rounds), "success rate and size per round"),
            '<h2 id="entropy-section">Joint entropy per round</h2>',
            _img(plot_entropy(rounds), "joint entropy per round")]
    return out, 2


def _section_histograms(groups: dict[tuple[str, str], KeyPoses]) -> tuple[list[str], int]:
    out = ['<h2 id="histograms-section">Key-pose joint histograms</h2>',
           f"<p>Per hand, one panel per actuated joint: <code>key_joint_pos_rad</code> [rad] of each task, "
           f"{HIST_BINS} bins over the range of the hand's values (the release stores no joint limits); "
           "joint names from the files' <code>dexdata.joint_names</code> metadata.</p>"]
    n = 0
    by_hand: dict[tuple[str, tuple[str, ...]], list[KeyPoses]] = {}
    for (_, hand), g in sorted(groups.items()):
        by_hand.setdefault((hand, g.joint_names), []).append(g)
    if not by_hand:
        out.append('<p class="note">No data files.</p>')
    for (hand, names), gs in sorted(by_hand.items()):
        tasks = ", ".join(g.task for g in gs)
        out.append(f"<h3>{_e(hand)} ({_e(tasks)})</h3>")
        if not names or not any(len(_finite_rows(g.q)) for g in gs):
            out.append('<p class="note">No key poses.</p>')
            continue
        out.append(_img(plot_joint_histograms(gs, f"{hand}: key-pose joints [rad]"), f"{hand} joint histograms"))
        n += 1
    return out, n


def _section_diversity(groups: dict[tuple[str, str], KeyPoses], previous_dir: Path | None,
                       previous_version: str | None) -> tuple[list[str], dict[str, Any] | None]:
    out = ['<h2 id="diversity-section">Diversity against the previous release</h2>']
    if previous_dir is None:
        out.append('<p id="no-previous">No previous release: this is the first published version of this '
                   "release name (nothing to compare with).</p>")
        return out, None
    prev = read_key_poses(previous_dir)
    result = {f"{t}/{h}": diversity(groups.get((t, h)), prev.get((t, h)))
              for t, h in sorted(set(groups) | set(prev))}
    out += [f'<p>Previous release: version <span id="previous-version">{_e(previous_version)}</span>.</p>',
            "<p>Per task/hand: <b>before</b> / <b>after</b> rows in the previous / this release; <b>new</b> rows "
            "whose <code>demo_id</code> the previous release lacks, <b>removed</b> the reverse. "
            f"<b>H before</b> / <b>H after</b>: mean over joints of the key-pose joint entropy (nats), each "
            f"joint binned into {DIVERSITY_BINS} equal bins over a common range, [min, max] of that joint "
            f"over both releases (at most log {DIVERSITY_BINS} = {math.log(DIVERSITY_BINS):.2f}). "
            "<b>NN new→previous</b>: mean Euclidean distance [rad] over the actuated joints from each new key "
            "pose to its nearest key pose in the previous release. <b>NN within previous</b>: mean distance "
            "from each previous key pose to its nearest other previous one, the scale to read the former "
            f"against. Both NN measures use at most {NN_MAX_POSES:,} poses per side (a fixed-seed subsample). "
            "— : undefined (no rows on a side, joint names that differ).</p>"]
    header = ["task", "hand", "before", "after", "new", "removed", "joints", "H before", "H after", "ΔH",
              "NN new→previous [rad]", "NN within previous [rad]", "note"]
    rows = []
    for key, d in result.items():
        task, hand = key.split("/", 1)
        dh = (d["h_mean_after"] - d["h_mean_before"]
              if d["h_mean_after"] is not None and d["h_mean_before"] is not None else None)
        rows.append([task, hand, d["before"], d["after"], d["new"], d["removed"], d["joints"], d["h_mean_before"],
                     d["h_mean_after"], dh, d["nn_new_to_previous_rad"], d["nn_within_previous_rad"], d["note"]])
    out.append(_table("diversity", header, rows) if rows else '<p class="note">Neither release has data files.</p>')
    return out, result


def _section_pictures(release_dir: Path, groups: dict[tuple[str, str], KeyPoses],
                      workdir: Path | None) -> tuple[list[str], int]:
    """The grid of rendered key poses per hand (dexdata.release.pictures), or the reason it is missing."""
    hands = sorted({h for _, h in groups})
    b64, note = key_pose_grid(release_dir, workdir, hands)
    out = ['<h2 id="pictures-section">Grasp pictures</h2>', f'<p id="pictures-note">{_e(note)}</p>']
    if b64 is not None:
        out.append(_img(b64, "key poses (hand and object) per hand: successes and failures"))
    return out, int(b64 is not None)


def write_report(release_dir: Path, out_html: Path, info: dict, rounds: list[dict],
                 previous_dir: Path | None = None, workdir: Path | None = None) -> dict:
    """Write ``out_html`` (module doc) for the release in ``release_dir`` (``data/`` only is read;
    ``info`` is its ``meta/info.json``), the generate summary rows ``rounds`` (may be empty) and the
    previous published version ``previous_dir`` (or None). Returns a summary for the manifest:
    ``figures``, ``total``, ``by_task_hand``, ``previous_version`` and ``diversity`` (per
    task/hand, :func:`diversity`'s dict; None without a previous release)."""
    groups = read_key_poses(Path(release_dir))
    name, version = str(info.get("name", "")), str(info.get("version", ""))
    previous_version = None
    if previous_dir is not None:
        previous_dir = Path(previous_dir)
        p_info = previous_dir / "meta" / "info.json"
        previous_version = (json.loads(p_info.read_text()).get("version") if p_info.is_file() else None) \
            or previous_dir.name
    counts = _counts(groups)
    rounds_html, n_rounds_fig = _section_rounds(list(rounds or []))
    hist_html, n_hist_fig = _section_histograms(groups)
    div_html, div = _section_diversity(groups, previous_dir, previous_version)
    pic_html, n_pic_fig = _section_pictures(Path(release_dir), groups, workdir)
    title = f"{name} {version}"
    fps = info.get("fps")
    body = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{_e(title)}</title>", f"<style>\n{CSS}\n</style>", "</head>", "<body>",
        f'<h1 id="title">{_e(name)} <span id="version">{_e(version)}</span></h1>',
        f"<p>Dexterous-hand demonstrations, format {_e(info.get('format_version', '?'))}, "
        f"{counts['total']} demonstrations, frame rate "
        f"{_e(json.dumps(fps, sort_keys=True) if fps is not None else '?')} Hz. Columns: docs/release.md; "
        "provenance: meta/manifest.json.</p>",
        '<p>Sections: <a href="#counts-section">demonstrations</a> · <a href="#objects-section">per object</a> · '
        '<a href="#rounds-section">engine rounds</a> · <a href="#histograms-section">joint histograms</a> · '
        '<a href="#diversity-section">diversity</a> · <a href="#pictures-section">grasp pictures</a></p>',
        *_section_counts(groups, info), *_section_objects(groups), *rounds_html, *hist_html, *div_html,
        *pic_html,
        "</body>", "</html>", "",
    ]
    text = "\n".join(body)
    out_html = Path(out_html)
    with atomic_path(out_html) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
    return {"figures": n_rounds_fig + n_hist_fig + n_pic_fig, "total": counts["total"],
            "by_task_hand": counts["by_task_hand"],
            "previous_version": previous_version, "diversity": div}
