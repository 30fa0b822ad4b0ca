"""Before/after figures and statistics of the debias step (PNG through matplotlib's Agg canvas,
CSV and JSON of the numbers).

- Joint-value histograms (the Dex1B diversity figure): one panel per actuated joint, the 'before'
  and 'after' datasets' values as two overlaid density histograms over the joint's range.
- Associated-point coverage per object: the share of the object's points that are the associated
  point of at least one success, before vs after (:data:`schema.COVERAGE`).
- Joint entropy per round: H mean / H std over joints, from :mod:`dexdata.metrics.entropy` (10000
  and 100 bins, nats; :data:`schema.ENTROPY`).

Figures are drawn on a ``matplotlib.figure.Figure`` with an explicit ``FigureCanvasAgg``: no
pyplot state and no global backend switch.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pyarrow as pa

from dexdata.debias import schema
from dexdata.debias.associate import HandHeading, associate_grasps, grasp_arrays, point_indices_by_object
from dexdata.debias.frequency import counts_by_object, point_counts_table
from dexdata.debias.objects import PointClouds
from dexdata.errors import DexdataError
from dexdata.io import atomic_path, write_json
from dexdata.metrics.entropy import COARSE_BINS, ENTROPY_BINS, entropy_summary

HIST_BINS = 30


def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save_png(fig, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


def write_csv(table: pa.Table, path: str | Path) -> None:
    """A table of scalar columns as CSV, atomically."""
    import pyarrow.csv as pcsv

    with atomic_path(path) as tmp:
        pcsv.write_csv(table, tmp)


def joint_limits(hand: HandHeading) -> tuple[np.ndarray, np.ndarray]:
    """(A,) lower and upper limits [rad] of the hand's actuated joints."""
    lo, hi = hand.kin.joint_limits()
    return lo.cpu().numpy().astype(np.float64), hi.cpu().numpy().astype(np.float64)


def joint_values(grasps: pa.Table, hand: HandHeading, where: str = "grasp table") -> np.ndarray:
    """(M, A) actuated joint values [rad] in ``hand.joint_names`` order (checked, see grasp_arrays)."""
    return grasp_arrays(grasps, hand, where)["q"]


def plot_joint_histograms(q_before: np.ndarray, q_after: np.ndarray, joint_names: Sequence[str],
                          lower: np.ndarray, upper: np.ndarray, out_png: str | Path, bins: int = HIST_BINS,
                          labels: tuple[str, str] = ("before", "after"), title: str | None = None) -> None:
    """One panel per joint: density histograms of ``q_before`` (M1, A) and ``q_after`` (M2, A)
    [rad] over [lower, upper] (A,), overlaid; written to ``out_png``."""
    qb, qa = np.asarray(q_before, np.float64), np.asarray(q_after, np.float64)
    a = len(joint_names)
    for name, q in (("q_before", qb), ("q_after", qa)):
        if q.ndim != 2 or q.shape[1] != a:
            raise DexdataError(f"{name}: expected (M, {a}) joint values, got {q.shape}")
    ncols = min(6, max(1, a))
    nrows = max(1, math.ceil(a / ncols))
    fig = _figure(2.6 * ncols, 2.0 * nrows + 0.6)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for j in range(nrows * ncols):
        ax = axes[j // ncols][j % ncols]
        if j >= a:
            ax.set_visible(False)
            continue
        lo, hi = float(lower[j]), float(upper[j])
        edges = np.linspace(lo, hi, bins + 1) if hi > lo else np.linspace(lo - 0.5, lo + 0.5, bins + 1)
        for q, lab, colour in ((qb, labels[0], "tab:blue"), (qa, labels[1], "tab:orange")):
            if len(q):
                ax.hist(np.clip(q[:, j], edges[0], edges[-1]), bins=edges, density=True, alpha=0.5,
                        color=colour, label=f"{lab} ({len(q)})")
        ax.set_title(joint_names[j], fontsize=8)
        ax.tick_params(labelsize=6)
        ax.set_yticks([])
    axes[0][0].legend(fontsize=6)
    fig.suptitle(title or "joint values [rad]", fontsize=10)
    fig.tight_layout()
    _save_png(fig, out_png)


def coverage_table(counts_before: pa.Table, counts_after: pa.Table) -> pa.Table:
    """:data:`schema.COVERAGE` over the union of objects of two :data:`schema.POINT_COUNTS` tables."""
    before, after = counts_by_object(counts_before), counts_by_object(counts_after)
    rows = []
    for oid in sorted(set(before) | set(after)):
        b, a = before.get(oid), after.get(oid)
        n = len(a if a is not None else b)
        b = np.zeros(n, np.int64) if b is None else b
        a = np.zeros(n, np.int64) if a is None else a
        if len(a) != len(b):
            raise DexdataError(f"object {oid!r}: {len(b)} points before, {len(a)} after")
        rows.append({"object_id": oid, "num_points": n, "successes_before": int(b.sum()),
                     "successes_after": int(a.sum()), "points_associated_before": int((b > 0).sum()),
                     "points_associated_after": int((a > 0).sum()),
                     "coverage_before": float((b > 0).mean()) if n else 0.0,
                     "coverage_after": float((a > 0).mean()) if n else 0.0})
    return schema.to_table(rows, schema.COVERAGE)


def plot_coverage(coverage: pa.Table, out_png: str | Path, labels: tuple[str, str] = ("before", "after")) -> None:
    """Bar chart: per object, the share of points ever associated, before vs after."""
    ids = coverage.column("object_id").to_pylist()
    b = np.asarray(coverage.column("coverage_before").to_pylist(), np.float64)
    a = np.asarray(coverage.column("coverage_after").to_pylist(), np.float64)
    fig = _figure(max(4.0, 0.35 * len(ids) + 1.5), 3.6)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(ids))
    ax.bar(x - 0.2, b, 0.4, label=f"{labels[0]} (mean {b.mean() if len(b) else 0:.3f})", color="tab:blue")
    ax.bar(x + 0.2, a, 0.4, label=f"{labels[1]} (mean {a.mean() if len(a) else 0:.3f})", color="tab:orange")
    ax.set_xticks(x)
    ax.set_xticklabels(ids, rotation=70, ha="right", fontsize=6)
    ax.set_ylabel("share of points ever associated")
    ax.set_title("associated-point coverage per object")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save_png(fig, out_png)


def entropy_per_round(q_by_round: Mapping[int, np.ndarray], lower: np.ndarray, upper: np.ndarray,
                      hand: str) -> pa.Table:
    """:data:`schema.ENTROPY` rows, one per round (sorted), from joint values (M_r, A) [rad].

    H mean / H std are :func:`dexdata.metrics.entropy.entropy_summary` with 10000 and with 100
    bins over the joint limits.
    """
    rows = []
    for r in sorted(q_by_round):
        q = np.asarray(q_by_round[r], np.float64)
        hm, hs = entropy_summary(q, lower, upper, ENTROPY_BINS)
        hm100, hs100 = entropy_summary(q, lower, upper, COARSE_BINS)
        rows.append({"round": int(r), "hand": hand, "num_grasps": int(len(q)), "h_mean": hm, "h_std": hs,
                     "h_mean_100": hm100, "h_std_100": hs100})
    return schema.to_table(rows, schema.ENTROPY)


def plot_entropy(entropy: pa.Table, out_png: str | Path) -> None:
    """H mean (with H std as error bars) per round, 10000 and 100 bins."""
    r = np.asarray(entropy.column("round").to_pylist())
    fig = _figure(5.0, 3.4)
    ax = fig.add_subplot(1, 1, 1)
    series = (("h_mean", "h_std", f"{ENTROPY_BINS} bins"), ("h_mean_100", "h_std_100", f"{COARSE_BINS} bins"))
    for col, std, lab in series:
        ax.errorbar(r, entropy.column(col).to_pylist(), yerr=entropy.column(std).to_pylist(), marker="o",
                    capsize=3, label=lab)
    ax.set_xlabel("round")
    ax.set_ylabel("joint entropy [nats]")
    ax.set_xticks(r)
    ax.set_title("joint entropy per round (H mean, bars: H std)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save_png(fig, out_png)


REPORT_FILES = {
    "joint_histograms": "joint_histograms.png",
    "coverage_png": "coverage.png",
    "coverage_csv": "coverage.csv",
    "entropy_png": "entropy.png",
    "entropy_csv": "entropy.csv",
    "json": "debias_report.json",
}


def write_debias_report(rounds: Mapping[int, pa.Table], object_dirs: Sequence[str | Path],
                        hand: HandHeading | str | Path, out_dir: str | Path,
                        near_side_band_m: float | None = None) -> dict[str, Any]:
    """Every figure and table of the module doc for one hand, 'before' = the first round's
    dataset and 'after' = the last one's (``rounds``: round -> successes, grasp-table columns).

    Writes :data:`REPORT_FILES` into ``out_dir`` and returns the JSON's content.
    """
    if not rounds:
        raise DexdataError("debias report: no rounds given")
    heading = hand if isinstance(hand, HandHeading) else HandHeading.load(hand)
    clouds = PointClouds(object_dirs)
    out = Path(out_dir)
    lo, hi = joint_limits(heading)
    first, last = min(rounds), max(rounds)
    q = {r: joint_values(t, heading, f"round {r} dataset") for r, t in rounds.items()}
    num_points = {o: clouds.num_points(o) for o in clouds.object_ids}
    counts = {}
    for r in (first, last):
        assoc = associate_grasps(rounds[r], clouds, heading, near_side_band_m, where=f"round {r} dataset")
        counts[r] = point_counts_table(point_indices_by_object(assoc), num_points)
    labels = (f"round {first}", f"round {last}")
    plot_joint_histograms(q[first], q[last], heading.joint_names, lo, hi, out / REPORT_FILES["joint_histograms"],
                          labels=labels, title=f"{heading.name}: joint values [rad], {labels[0]} vs {labels[1]}")
    cov = coverage_table(counts[first], counts[last])
    plot_coverage(cov, out / REPORT_FILES["coverage_png"], labels)
    write_csv(cov, out / REPORT_FILES["coverage_csv"])
    ent = entropy_per_round(q, lo, hi, heading.name)
    plot_entropy(ent, out / REPORT_FILES["entropy_png"])
    write_csv(ent, out / REPORT_FILES["entropy_csv"])
    cb = np.asarray(cov.column("coverage_before").to_pylist())
    ca = np.asarray(cov.column("coverage_after").to_pylist())
    report = {
        "hand": heading.name, "rounds": sorted(int(r) for r in rounds), "before_round": int(first),
        "after_round": int(last),
        "entropy": ent.to_pylist(),
        "coverage_mean_before": float(cb.mean()) if len(cb) else 0.0,
        "coverage_mean_after": float(ca.mean()) if len(ca) else 0.0,
        "coverage": cov.to_pylist(),
        "files": dict(REPORT_FILES),
    }
    write_json(out / REPORT_FILES["json"], report)
    return report
