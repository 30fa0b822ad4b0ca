"""Before/after figures and statistics; the documentation names every column."""

from __future__ import annotations

import numpy as np
import pyarrow.csv as pcsv
import pytest

from debias_helpers import grasp_rows_table, mid_joints, pose_pointing_at
from dexdata.debias import schema
from dexdata.debias.associate import quat_wxyz_to_matrix
from dexdata.debias.frequency import point_counts_table
from dexdata.debias.objects import load_unit_points
from dexdata.debias.report import (
    REPORT_FILES, coverage_table, entropy_per_round, joint_limits, plot_joint_histograms, write_debias_report,
)
from dexdata.errors import DexdataError
from dexdata.metrics.entropy import COARSE_BINS, ENTROPY_BINS, entropy_summary


def test_entropy_per_round_is_the_metrics_entropy(heading_hand):
    hand = heading_hand("inspire")
    lo, hi = joint_limits(hand)
    rng = np.random.default_rng(0)
    rounds = {0: lo + (hi - lo) * rng.uniform(0.4, 0.6, (50, len(lo))),
              2: lo + (hi - lo) * rng.uniform(0.0, 1.0, (400, len(lo))),
              1: lo + (hi - lo) * rng.uniform(0.2, 0.8, (200, len(lo)))}
    t = entropy_per_round(rounds, lo, hi, hand.name)
    assert t.column("round").to_pylist() == [0, 1, 2]
    for row in t.to_pylist():
        q = rounds[row["round"]]
        assert (row["h_mean"], row["h_std"]) == pytest.approx(entropy_summary(q, lo, hi, ENTROPY_BINS))
        assert (row["h_mean_100"], row["h_std_100"]) == pytest.approx(entropy_summary(q, lo, hi, COARSE_BINS))
        assert row["num_grasps"] == len(q)
    h100 = t.column("h_mean_100").to_pylist()
    assert h100[0] < h100[1] < h100[2]  # wider spread, more entropy


def test_coverage_table_counts_points_ever_associated():
    before = point_counts_table({"a": np.array([0, 0, 1])}, {"a": 4, "b": 2})
    after = point_counts_table({"a": np.array([0, 0, 1, 2, 3]), "b": np.array([1])}, {"a": 4, "b": 2})
    rows = {r["object_id"]: r for r in coverage_table(before, after).to_pylist()}
    assert rows["a"]["coverage_before"] == 0.5 and rows["a"]["coverage_after"] == 1.0
    assert rows["b"]["coverage_before"] == 0.0 and rows["b"]["coverage_after"] == 0.5
    assert rows["a"]["successes_after"] == 5 and rows["b"]["points_associated_after"] == 1


def test_joint_histograms_reject_mismatched_shapes(tmp_path):
    with pytest.raises(DexdataError, match="q_after"):
        plot_joint_histograms(np.zeros((3, 2)), np.zeros((3, 5)), ["a", "b"], np.zeros(2), np.ones(2),
                              tmp_path / "h.png")


def test_report_writes_figures_and_numbers(debias_objects, heading_hand, tmp_path):
    import pyarrow.parquet as pq

    hand = heading_hand("inspire")
    oid, d = sorted(debias_objects.items())[0]
    p = pq.read_table(d / "stable" / "stable_poses.parquet").to_pylist()[0]
    rot = quat_wxyz_to_matrix(np.asarray(p["quat_wxyz_table"]))[0]
    cloud = load_unit_points(d)
    pts, nrm = cloud[:, :3] * 0.08 @ rot.T + p["pos_table_m"], cloud[:, 3:] @ rot.T
    up = np.flatnonzero(nrm[:, 2] > 0.5)
    rng = np.random.default_rng(0)

    def rows(targets, spread):
        out = []
        for k in targets:
            q = mid_joints(hand) + rng.uniform(-spread, spread, hand.kin.num_actuated)
            root_pos, root_quat = pose_pointing_at(hand, pts[k], -nrm[k], q, 0.05)
            out.append({"object_id": oid, "object_pos_world_m": p["pos_table_m"],
                        "object_quat_wxyz_world": p["quat_wxyz_table"], "root_pos_world_m": root_pos,
                        "root_quat_wxyz_world": root_quat, "q": q})
        return out

    r0 = rows(up[:2].repeat(3), 0.05)  # six grasps on two points
    r1 = r0 + rows(up[2:12], 0.3)  # plus ten more on ten new points
    report = write_debias_report({0: grasp_rows_table(hand, r0), 1: grasp_rows_table(hand, r1)},
                                 list(debias_objects.values()), hand, tmp_path)
    for name in REPORT_FILES.values():
        assert (tmp_path / name).is_file() and (tmp_path / name).stat().st_size > 0, name
    assert (tmp_path / REPORT_FILES["joint_histograms"]).read_bytes()[:4] == b"\x89PNG"
    cov = {r["object_id"]: r for r in report["coverage"]}
    assert cov[oid]["points_associated_before"] == 2 and cov[oid]["points_associated_after"] == 12
    assert report["coverage_mean_after"] > report["coverage_mean_before"]
    ent = pcsv.read_csv(tmp_path / REPORT_FILES["entropy_csv"]).to_pylist()
    assert [e["round"] for e in ent] == [0, 1] and ent[1]["h_mean_100"] > ent[0]["h_mean_100"]
    assert pcsv.read_csv(tmp_path / REPORT_FILES["coverage_csv"]).num_rows == len(debias_objects)


def test_every_debias_table_column_is_documented():
    from dexdata.config import REPO_ROOT

    text = (REPO_ROOT / "docs" / "debias.md").read_text()
    for name, s in schema.ALL.items():
        assert f"### `{name}`" in text, name
        for field in s:
            assert f"`{field.name}`" in text, (name, field.name)
