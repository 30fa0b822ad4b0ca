"""The learning curve's pieces: nested seeded subsets, the curve table, figure and Markdown."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from dexdata.evaluate.curve import (CURVE_COLUMNS, check_train_sizes, curve_markdown, model_name, nested_subsets,
                                    write_learning_curve)


def test_subsets_are_nested_seeded_and_sized():
    subsets = nested_subsets(500, [10, 50, 200], seed=7, where="t")
    assert [len(s) for s in subsets.values()] == [10, 50, 200]
    assert set(subsets[10]) < set(subsets[50]) < set(subsets[200])
    assert all(np.all(np.diff(s) > 0) for s in subsets.values())  # sorted rows, no repeats
    again = nested_subsets(500, [10, 50, 200], seed=7, where="t")
    assert all(np.array_equal(subsets[n], again[n]) for n in subsets)
    other = nested_subsets(500, [10, 50, 200], seed=8, where="t")
    assert not np.array_equal(subsets[50], other[50])
    # a random draw, not the first rows of the table
    assert not np.array_equal(subsets[200], np.arange(200))
    assert np.array_equal(nested_subsets(5, [5], seed=0, where="t")[5], np.arange(5))


def test_model_names():
    assert model_name("no_sdf", None) == "no_sdf" and model_name("full", 300) == "full_n300"


def test_bad_sizes_name_the_key_and_the_table():
    with pytest.raises(ValueError, match="600 is more than the 500 training poses of shadow seeds"):
        nested_subsets(500, [100, 600], seed=0, where="shadow seeds")
    for bad, why in (([], "empty"), ([0, 3], ">= 1"), ([30, 10], "strictly increasing"),
                     ([10, 10], "strictly increasing")):
        with pytest.raises(ValueError, match=f"evaluate.train_sizes: .*{why}"):
            check_train_sizes(bad)


def _row(n, variant, post_opt, sr):
    return {"hand": "shadow", "train_size": n, "variant": variant, "post_opt": post_opt, "train_objects": 3,
            "final_loss": 1.0 / n, "sr_any": sr, "sr_all6": sr / 2, "sim_any": sr, "pen_mean_mm": 5.0 - sr,
            "pen_ok_rate": 0.5, "q1_mean": 0.01 * n, "q1_valid_mean": 0.0, "h_mean_100": 2.0, "seconds_train": 1.0}


def test_curve_table_figure_and_markdown(tmp_path):
    results = [_row(n, v, p, 0.001 * n + (0.1 if p else 0.0)) for n in (100, 10) for v in ("no_sdf", "full")
               for p in (False, True)]
    rows = write_learning_curve(results, tmp_path / "c.csv", tmp_path / "c.png", "t")
    assert [(r["variant"], r["post_opt"], r["train_size"]) for r in rows][:4] == [
        ("full", False, 10), ("full", False, 100), ("full", True, 10), ("full", True, 100)]
    with open(tmp_path / "c.csv") as f:
        read = list(csv.DictReader(f))
    assert list(read[0]) == list(CURVE_COLUMNS) and len(read) == 8
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"
    md = curve_markdown(results)
    assert "n=10: SR any / all 6 %" in md.splitlines()[0] and "n=100" in md.splitlines()[0]
    assert "| shadow | full | yes | 11.0 / 5.5 | 20.0 / 10.0 |" in md
    assert md.splitlines()[2].startswith("| shadow | full | no |")  # full first, then the ablations
    with pytest.raises(ValueError, match="no train_size"):
        write_learning_curve([{**results[0], "train_size": None}], tmp_path / "x.csv", tmp_path / "x.png", "t")
