"""The label-agreement study's code (benchmarks/agreement_pool.py, benchmarks/agreement.py): the
agreement numbers of known label vectors, the stratified selection and split, the seeded
perturbation, the study folder's hand copy. No physics runs."""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[3] / "benchmarks"


def _load(name: str):
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def pool():
    return _load("agreement_pool")


@pytest.fixture(scope="module")
def study():
    pytest.importorskip("mujoco")
    return _load("agreement")


def test_kappa_and_confusion_of_known_labels(study):
    # 10 pairs: both 4, reference only 1, other only 2, neither 3
    ref = [True] * 5 + [False] * 5
    other = [True, True, True, True, False, True, True, False, False, False]
    pairs = list(zip(ref, other))
    assert study.confusion(pairs) == (4, 1, 2, 3)
    agree, kappa = study.agreement(pairs)
    assert agree == pytest.approx(0.7)
    # chance = 0.5 * 0.6 + 0.5 * 0.4 = 0.5 -> kappa = (0.7 - 0.5) / 0.5
    assert kappa == pytest.approx(0.4)
    assert study.agreement([(a, a) for a in ref]) == (1.0, 1.0)
    assert study.agreement([(a, not a) for a in ref])[1] == pytest.approx(-1.0)
    lab = lambda ok, d: {"success": ok, "reason": "ok" if ok else "dropped", "rise_m": d, "com_displacement_m": d}
    c = study.compare([lab(a, float(i)) for i, a in enumerate(ref)], [lab(b, 2.0 * i) for i, b in enumerate(other)])
    assert (c["both"], c["ref_only"], c["other_only"], c["neither"]) == (4, 1, 2, 3)
    assert c["r_displacement"] == pytest.approx(1.0) and c["r_rise"] == pytest.approx(1.0)
    assert c["disagreements"] == {"ok / dropped": 1, "dropped / ok": 2}
    assert c["ref_success"] == pytest.approx(0.5) and c["other_success"] == pytest.approx(0.6)


def test_failure_modes(study):
    lab = lambda ok, reason, rise: {"success": ok, "reason": reason, "rise_m": rise, "com_displacement_m": rise}
    ref = [lab(True, "ok", 0.4), lab(True, "ok", 0.4), lab(True, "ok", 0.41), lab(False, "dropped", 0.0),
           lab(True, "ok", 0.4), lab(False, "dropped", 0.1)]
    other = [lab(False, "dropped", 0.005), lab(False, "dropped", 0.2), lab(False, "never_touched", 0.0),
             lab(True, "ok", 0.4), lab(True, "ok", 0.42), lab(False, "dropped", 0.0)]
    assert study.failure_modes(ref, other) == {
        "other ok: never lifted (rise < 2 cm)": 1, "ref ok: lost during the lift or hold": 1,
        "ref ok: never lifted (rise < 2 cm)": 1, "ref ok: never touched": 1}
    g = study.rise_gap(ref, other)
    assert g["n"] == 1 and g["median_m"] == pytest.approx(0.02)


def test_balanced_selection(pool):
    # stratum a: 30 ok, 10 failed; b: 3 ok, 50 failed; c: 4 ok, 4 failed
    labels = [True] * 30 + [False] * 10 + [True] * 3 + [False] * 50 + [True] * 4 + [False] * 4
    strata = ["a"] * 40 + ["b"] * 53 + ["c"] * 8
    sel = pool.select_balanced(labels, strata, 20, seed=1)
    assert sel == pool.select_balanced(labels, strata, 20, seed=1)
    assert sel != pool.select_balanced(labels, strata, 20, seed=2)
    got = Counter((strata[i], labels[i]) for i in sel)
    assert got == {("a", True): 10, ("a", False): 10, ("b", True): 3, ("b", False): 17,
                   ("c", True): 4, ("c", False): 4}
    assert len(set(sel)) == len(sel) == 48
    # a stratum short of failures fills up with successes (to per_stratum, or to fill_to)
    sel = pool.select_balanced([True] * 30 + [False] * 2, ["x"] * 32, 20, seed=0)
    assert Counter(i < 30 for i in sel) == {True: 18, False: 2}
    sel = pool.select_balanced(labels, strata, 20, seed=1, fill_to=8)
    got = Counter((strata[i], labels[i]) for i in sel)
    assert got == {("a", True): 10, ("a", False): 10, ("b", True): 3, ("b", False): 5,
                   ("c", True): 4, ("c", False): 4}
    sel = pool.select_balanced([False] * 30, ["y"] * 30, 20, seed=0, fill_to=8)
    assert len(sel) == 8


def test_stratified_halves(pool):
    strata = ["a"] * 10 + ["b"] * 7 + ["c"] * 1
    h = pool.split_halves(strata, seed=3)
    assert h == pool.split_halves(strata, seed=3)
    got = Counter(zip(strata, h))
    assert got == {("a", "cal"): 5, ("a", "held"): 5, ("b", "cal"): 3, ("b", "held"): 4, ("c", "held"): 1}


def test_perturbation_is_seeded_and_bounded(pool):
    rng = np.random.default_rng(0)
    frames = rng.normal(size=(64, 12)).astype(np.float32)
    pos, quat = [0.01, -0.02, 0.05], [1.0, 0.0, 0.0, 0.0]
    pp = pool.PerturbParams()
    seed = pool.candidate_seed(14, "inspire", "proc-box-0000", 0.08, 0, 3, "trajectories/inspire/s.parquet#2", 5)
    assert seed == pool.candidate_seed(14, "inspire", "proc-box-0000", 0.08, 0, 3, "trajectories/inspire/s.parquet#2", 5)
    assert seed != pool.candidate_seed(14, "inspire", "proc-box-0000", 0.08, 0, 3, "trajectories/inspire/s.parquet#2", 6)
    a = pool.perturb(frames, 35, pos, quat, seed, 5, pp)
    b = pool.perturb(frames, 35, pos, quat, seed, 5, pp)
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y)
    assert a[3] == b[3]
    f, p, q, pert = a
    assert np.hypot(pert["shift_x_m"], pert["shift_y_m"]) <= pp.max_shift_m
    assert abs(pert["yaw_rad"]) <= pp.max_yaw_rad and pp.squeeze_lo <= pert["squeeze_scale"] <= pp.squeeze_hi
    np.testing.assert_allclose(p, [0.01 + pert["shift_x_m"], -0.02 + pert["shift_y_m"], 0.05])
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert 2 * np.arccos(min(1.0, abs(q[0]))) == pytest.approx(abs(pert["yaw_rad"]), abs=1e-9)
    np.testing.assert_array_equal(f[:35], frames[:35])  # reach untouched
    np.testing.assert_array_equal(f[:, :6], frames[:, :6])  # root untouched
    s = pert["squeeze_scale"]
    np.testing.assert_allclose(f[40, 6:], frames[35, 6:] + s * (frames[40, 6:] - frames[35, 6:]), rtol=1e-5, atol=1e-6)
    # variant 0: the trajectory as it is; another seed: another perturbation
    f0, p0, q0, pert0 = pool.perturb(frames, 35, pos, quat, seed, 0, pp)
    np.testing.assert_array_equal(f0, frames)
    assert pert0 == {"shift_x_m": 0.0, "shift_y_m": 0.0, "yaw_rad": 0.0, "squeeze_scale": 1.0}
    assert pool.perturb(frames, 35, pos, quat, seed + 1, 5, pp)[3] != pert


def test_family_and_hand_copy(pool, tmp_path):
    assert pool.family_of("proc-l_shape-0009", "procedural:l_shape:123") == "l_shape"
    assert pool.family_of("proc-convex_hull-0011") == "convex_hull"
    assert pool.family_of("ycb-mug-07") == "ycb-mug"
    src = tmp_path / "src" / "model"
    (src).mkdir(parents=True)
    mesh = tmp_path / "elsewhere" / "finger.obj"
    mesh.parent.mkdir()
    mesh.write_text("v 0 0 0\n")
    (src / "model.json").write_text("{}")
    (src / "sim_floating.urdf").write_text(f'<robot><mesh filename="{mesh}"/><mesh filename="{mesh}"/></robot>')
    pool.copy_hand_model(src, tmp_path / "dst" / "model")
    text = (tmp_path / "dst" / "model" / "sim_floating.urdf").read_text()
    assert str(mesh) not in text and text.count('filename="meshes/000_finger.obj"') == 2
    assert (tmp_path / "dst" / "model" / "meshes" / "000_finger.obj").read_text() == "v 0 0 0\n"
    assert (tmp_path / "dst" / "model" / "model.json").is_file()


def test_items_round_trip_without_pyarrow(pool, tmp_path, monkeypatch):
    rows = [{"hand": h, "object_id": f"proc-box-{i:04d}", "variant": i, "sapien_success": i % 2 == 0,
             "object_pos_world_m": [0.0, 0.0, 0.1 * i], "frames": np.full((4, w), i, np.float32)}
            for i, (h, w) in enumerate([("shadow", 28), ("inspire", 12), ("shadow", 28)])]
    pool.write_items(tmp_path, rows)
    (tmp_path / "study.json").write_text("{}")
    _, back = pool.read_study(tmp_path)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)  # import fails: items.json + frames.npz
    _, fallback = pool.read_study(tmp_path)
    for got in (back, fallback):
        assert [r["variant"] for r in got] == [0, 1, 2]
        for r, g in zip(rows, got):
            np.testing.assert_array_equal(np.asarray(g["frames"], np.float32), r["frames"])
            assert g["object_pos_world_m"] == r["object_pos_world_m"] and g["sapien_success"] == r["sapien_success"]
