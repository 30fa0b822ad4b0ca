"""The learning curve of the synthesis evaluation (``evaluate.train_sizes``).

DexSimple is trained again on nested random subsets of the training poses, one per size: one
seeded permutation of the training table's rows, and the subset of size n is its first n rows, so
every larger subset holds every smaller one and the curve moves with the data, not with the draw.
Everything else is shared by every size (initial weights, batches' seeds, test items, z draws,
E_post draws; :func:`dexdata.evaluate.stage.evaluate_synthesis`).

Outputs: the curve table (CSV, one row per (variant, post_opt, train size): the rates and means
of :data:`CURVE_COLUMNS`) and a figure (SR any, SR all 6, mean penetration and Q1 against the
training-set size; one colour per variant, solid after E_post, dashed as sampled), and the Markdown
table of :func:`curve_markdown`.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from dexdata.io import atomic_path, write_figure_png

# the curve table's columns (a subset of the results table's, train_size first)
CURVE_COLUMNS = ("train_size", "variant", "post_opt", "train_objects", "final_loss", "sr_any", "sr_all6",
                 "sim_any", "pen_mean_mm", "pen_ok_rate", "q1_mean", "q1_valid_mean", "h_mean_100")
# the figure's panels: (column, axis label, scale applied)
PANELS = (("sr_any", "SR any %", 100.0), ("sr_all6", "SR all 6 %", 100.0), ("pen_mean_mm", "pen mean mm", 1.0),
          ("q1_mean", "Q1", 1.0))


def model_name(variant: str, train_size: int | None) -> str:
    """A model's file name stem (checkpoint, training curves): the variant, with ``_n<size>`` on a
    learning curve (the rules' model outputs use it too)."""
    return variant if train_size is None else f"{variant}_n{int(train_size)}"


def check_train_sizes(sizes: Sequence[int]) -> tuple[int, ...]:
    """``evaluate.train_sizes`` as a strictly increasing tuple (raises naming the key)."""
    sizes = tuple(int(n) for n in sizes)
    if not sizes:
        raise ValueError("evaluate.train_sizes: empty (null for no learning curve)")
    if any(n < 1 for n in sizes):
        raise ValueError(f"evaluate.train_sizes: every size must be >= 1 ({list(sizes)})")
    if any(b <= a for a, b in zip(sizes, sizes[1:])):
        raise ValueError(f"evaluate.train_sizes: must be strictly increasing ({list(sizes)})")
    return sizes


def nested_subsets(num_rows: int, sizes: Sequence[int], seed: int, where: str) -> dict[int, np.ndarray]:
    """Train size -> the row indices (sorted) of its subset of a table of ``num_rows`` rows.

    The subsets are prefixes of one permutation drawn with ``seed``, so subset(n) is inside
    subset(m) for n < m. ``where`` names the training table in the error of a size larger than it.
    """
    sizes = check_train_sizes(sizes)
    if sizes[-1] > num_rows:
        raise ValueError(f"evaluate.train_sizes: {sizes[-1]} is more than the {num_rows} training poses of "
                         f"{where} (lower the sizes, or seed more grasps: grasp.grasps_per_item)")
    order = np.random.default_rng(seed).permutation(num_rows)
    return {n: np.sort(order[:n]) for n in sizes}


def curve_rows(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The results rows reduced to the curve's columns, sorted by (variant, post_opt, train_size)."""
    rows = [{k: r[k] for k in CURVE_COLUMNS} for r in results]
    return sorted(rows, key=lambda r: (r["variant"], r["post_opt"], r["train_size"]))


def write_learning_curve(results: Sequence[dict[str, Any]], out_csv: str | Path, out_png: str | Path,
                         title: str) -> list[dict[str, Any]]:
    """The curve table (CSV) and figure (PNG) of one hand's results rows (each with ``train_size``)."""
    missing = [i for i, r in enumerate(results) if r.get("train_size") is None]
    if missing or not results:
        raise ValueError(f"learning curve: rows {missing or '(none)'} have no train_size")
    rows = curve_rows(results)
    with atomic_path(out_csv) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(CURVE_COLUMNS))
            w.writeheader()
            w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    variants = sorted({r["variant"] for r in rows}, key=lambda v: (v != "full", v))
    colours = {v: f"C{i}" for i, v in enumerate(variants)}
    fig, axes = plt.subplots(1, len(PANELS), figsize=(3.2 * len(PANELS), 3.2))
    for ax, (key, label, factor) in zip(axes, PANELS):
        for v in variants:
            for post_opt, style in ((True, "-"), (False, "--")):
                pts = [(r["train_size"], factor * r[key]) for r in rows
                       if r["variant"] == v and r["post_opt"] == post_opt]
                if pts:
                    x, y = zip(*pts)
                    ax.plot(x, y, style, marker="o", ms=3, color=colours[v],
                            label=f"{v}{' + E_post' if post_opt else ''}")
        ax.set_xscale("log")
        sizes = sorted({r["train_size"] for r in rows})
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("training poses")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    write_figure_png(fig, out_png)
    return rows


def curve_markdown(results: Sequence[dict[str, Any]]) -> str:
    """One line per (hand, variant, post-opt), one column per training-set size: SR any % / SR all 6 %
    (the curve at a glance; the full rows are the results table's)."""
    sizes = sorted({r["train_size"] for r in results})
    head = "| hand | variant | post-opt | " + " | ".join(f"n={n}: SR any / all 6 %" for n in sizes) + " |"
    lines = [head, "|---|---|---|" + "---:|" * len(sizes)]
    keys = sorted({(r["hand"], r["variant"], r["post_opt"]) for r in results},
                  key=lambda k: (k[0], k[1] != "full", k[1], k[2]))
    for hand, variant, post_opt in keys:
        by = {r["train_size"]: r for r in results
              if (r["hand"], r["variant"], r["post_opt"]) == (hand, variant, post_opt)}
        cells = [f"{100 * by[n]['sr_any']:.1f} / {100 * by[n]['sr_all6']:.1f}" if n in by else "" for n in sizes]
        lines.append(f"| {hand} | {variant} | {'yes' if post_opt else 'no'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
