"""The benchmark's results: every run's episodes -> ``benchmark/results.parquet`` (success rate
per task, hand, policy, training fraction and split), ``benchmark/results.md`` (the benchmark
table at the whole training set, then the data-scaling table) and ``benchmark/scaling.png``
(success vs training demonstrations, one line per task, hand, policy and split)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import pyarrow.parquet as pq

from dexdata.io import atomic_path, read_parquet, write_figure_png, write_parquet
from dexdata.policy.schema import RESULT_SCHEMA, to_table

RUN_META = b"dexdata.benchmark_run"  # episodes-file metadata: the run's training facts (JSON)


def run_rows(episodes_path: str | Path) -> list[dict]:
    """One results row per split of one run's episodes file."""
    path = Path(episodes_path)
    table = read_parquet(path, "benchmark episodes are missing (`python -m dexdata.policy evaluate` writes them)")
    raw = (table.schema.metadata or {}).get(RUN_META)
    if raw is None:
        raise ValueError(f"{path}: not a benchmark episodes file (no {RUN_META.decode()} metadata)")
    run = json.loads(raw)
    rows = table.to_pylist()
    out = []
    for split in run["splits"]:
        eps = [r for r in rows if r["split"] == split]
        n, k = len(eps), sum(r["success"] for r in eps)
        out.append({**{c: run[c] for c in ("task", "hand", "policy", "fraction", "train_demos", "release_sha256",
                                            "train_steps", "final_loss", "train_s")},
                    "split": split, "episodes": n, "successes": k, "success_rate": k / n if n else None,
                    "eval_s": sum(r["wall_s"] for r in eps)})
    return out


def _pct(rate) -> str:
    return "n/a" if rate is None else f"{100 * rate:.1f}"


def markdown_tables(rows: list[dict]) -> str:
    """The benchmark table (fraction 1) and the scaling table, as Markdown."""
    splits = sorted({r["split"] for r in rows}, key=("train", "test_seen", "test_unseen").index)
    full = [r for r in rows if r["fraction"] == 1.0]
    key = lambda r: (r["task"], r["hand"], r["policy"])  # noqa: E731
    lines = ["## Success rate (%), trained on every training demonstration", "",
             "| task | hand | policy | train demos | " + " | ".join(splits) + " |",
             "|---|---|---|---|" + "---|" * len(splits)]
    for k in sorted({key(r) for r in full}):
        by = {r["split"]: r for r in full if key(r) == k}
        first = next(iter(by.values()))
        lines.append(f"| {k[0]} | {k[1]} | {k[2]} | {first['train_demos']} | "
                     + " | ".join(f"{_pct(by[s]['success_rate'])} ({by[s]['successes']}/{by[s]['episodes']})"
                                  if s in by else "-" for s in splits) + " |")
    fractions = sorted({r["fraction"] for r in rows})
    lines += ["", "## Data scaling: success rate (%) vs share of the training demonstrations", "",
              "| task | hand | policy | split | " + " | ".join(f"{100 * f:g}%" for f in fractions) + " |",
              "|---|---|---|---|" + "---|" * len(fractions)]
    for k in sorted({key(r) for r in rows}):
        mine = [r for r in rows if key(r) == k]
        if len({r["fraction"] for r in mine}) < 2:
            continue
        for s in splits:
            by = {r["fraction"]: r for r in mine if r["split"] == s}
            lines.append(f"| {k[0]} | {k[1]} | {k[2]} | {s} | " + " | ".join(
                f"{_pct(by[f]['success_rate'])} (n={by[f]['train_demos']})" if f in by else "-"
                for f in fractions) + " |")
    return "\n".join(lines) + "\n"


def scaling_figure(rows: list[dict], png_path: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    groups = sorted({(r["task"], r["hand"], r["policy"], r["split"]) for r in rows})
    drawn = 0
    for g in groups:
        pts = sorted((r["train_demos"], r["success_rate"]) for r in rows
                     if (r["task"], r["hand"], r["policy"], r["split"]) == g and r["success_rate"] is not None)
        if len(pts) < 2:
            continue
        ax.plot([p[0] for p in pts], [100 * p[1] for p in pts], marker="o", lw=1, label=" / ".join(g))
        drawn += 1
    if not drawn:
        ax.text(0.5, 0.5, "one training size only: no scaling curve", ha="center", va="center", transform=ax.transAxes)
    ax.set_xscale("log")
    ax.set_xlabel("training demonstrations")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-2, 102)
    ax.set_title("Data scaling")
    if drawn:
        ax.legend(fontsize=6)
    write_figure_png(fig, png_path)


def write_results(episodes: Sequence[str | Path], out: str | Path, md: str | Path,
                  scaling_png: str | Path) -> list[dict]:
    rows = [r for p in episodes for r in run_rows(p)]
    rows.sort(key=lambda r: (r["task"], r["hand"], r["policy"], r["fraction"], r["split"]))
    write_parquet(out, to_table(rows, RESULT_SCHEMA))
    text = "# Benchmark results\n\n" + markdown_tables(rows)
    with atomic_path(md) as tmp:
        Path(tmp).write_text(text)
    scaling_figure(rows, scaling_png)
    return rows


def read_results(path: str | Path) -> list[dict]:
    return pq.read_table(path).to_pylist()
