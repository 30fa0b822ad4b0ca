"""Run every grasp metric on a grasp table: simulation success, Q1, max penetration, joint entropy.

Inputs are a grasp table (:mod:`dexdata.grasp.schema`) and the asset stage's outputs under the
work folder: ``assets/objects.parquet`` (mesh, CoACD parts, point cloud of each (object, scale))
and ``assets/hands/<hand>/model`` (``sim.urdf``, ``model.json``).

Per grasp (columns :data:`METRIC_FIELDS`): ``sim_hold_dirs`` (6 bools, +x -x +y -y +z -z),
``sim_success_all6``, ``sim_success_any`` (null when not simulated), ``q1``,
``max_penetration_m``, and ``q1_contacts``.

Summary per hand (the DexGraspNet benchmark's table, Dex1B appendix):

* ``sr_all6`` = mean(success_all6 & pen < ``PENETRATION_LIMIT_M``) (DexGraspNet's definition),
  ``sr_any`` = mean(success_any & pen < 5 mm) (the Dex1B appendix's wording), with
  ``PENETRATION_LIMIT_M`` = 5 mm (0.5 cm, the benchmark's ``thres_pen``);
* ``q1_mean`` over all grasps and ``q1_valid_mean`` (Q1 set to 0 where pen >= 5 mm, UGG's
  reported "valid" Q1);
* ``pen_mean_mm`` / ``pen_max_mm``: max penetration depth per grasp, mean and max over grasps;
* ``h_mean`` / ``h_std`` over actuated joints, with 10000 bins and with 100 bins (nats);
* ``sim_ms_per_grasp``: wall time of the six-direction test per grasp.

Configuration (all optional, defaults in the modules): ``cfg["metrics"]["sim_test"]``
(:class:`SimTestParams` fields), ``cfg["objects"]["sim"]`` (:class:`SimParams`). The six-direction
test runs on a :mod:`dexdata.physics` backend (``backend``, default ``"sapien"``), one batch per
hand with its grasps sorted by object (the SAPIEN test reuses one scene across a batch).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import pyarrow as pa

from dexdata import paths
from dexdata.grasp.schema import joint_names_of
from dexdata.hands.folders import load_model_dir
from dexdata.metrics import entropy, penetration, q1 as q1m
from dexdata.objects.folders import load_convex_parts
from dexdata.physics import DEFAULT_BACKEND, GraspTestItem, SimParams, SimTestParams, make_backend
from dexdata.tables import column as field_
from dexdata.transforms import quat_wxyz_to_matrix

PENETRATION_LIMIT_M = 0.005

METRIC_FIELDS: list[pa.Field] = [
    field_("sim_hold_dirs", pa.list_(pa.bool_(), 6), "",
       "object held (moved < 2 cm) under 9.8 m/s^2 along +x, -x, +y, -y, +z, -z (world); null if not simulated",
       nullable=True),
    field_("sim_success_all6", pa.bool_(), "", "held in all six directions (DexGraspNet); null if not simulated",
       nullable=True),
    field_("sim_success_any", pa.bool_(), "", "held in at least one direction (Dex1B appendix); null if not simulated",
       nullable=True),
    field_("q1", pa.float64(), "", "Q1: smallest wrench-hull facet distance (mu 1, 8 cone edges, torque x 10/m, contacts within 1 cm)"),
    field_("q1_contacts", pa.int32(), "", "links in contact (within 1 cm) used for Q1"),
    field_("max_penetration_m", pa.float64(), "m", "deepest object surface point inside the hand's collision geometry"),
]

REQUIRED_COLUMNS = ("object_id", "scale_m", "hand", "object_pos_world_m", "object_quat_wxyz_world",
                    "root_pos_world_m", "root_quat_wxyz_world", "joint_pos_rad")


def _transform(pos, quat_wxyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_wxyz_to_matrix(np.asarray(quat_wxyz, np.float64))
    t[:3, 3] = np.asarray(pos, np.float64)
    return t


def _as_frame(grasps) -> tuple[pd.DataFrame, dict[str, list[str]] | None]:
    if isinstance(grasps, pa.Table):

        try:
            names = joint_names_of(grasps.schema)
        except ValueError:
            names = None
        return grasps.to_pandas(), names
    if isinstance(grasps, pd.DataFrame):
        return grasps.reset_index(drop=True), None
    raise TypeError(f"expected a pyarrow Table or a pandas DataFrame, got {type(grasps).__name__}")


def check_grasps(df: pd.DataFrame) -> None:
    """Raise ValueError listing missing columns, or naming the first row with a NaN/malformed pose."""
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"grasp table lacks the column(s) {missing} (needed: {list(REQUIRED_COLUMNS)})")
    for col, size in (("object_pos_world_m", 3), ("object_quat_wxyz_world", 4), ("root_pos_world_m", 3),
                      ("root_quat_wxyz_world", 4), ("joint_pos_rad", None), ("scale_m", None)):
        for i, v in enumerate(df[col]):
            a = np.asarray(v if v is not None else [np.nan], dtype=np.float64).reshape(-1)
            if (size is not None and a.shape[0] != size) or not np.all(np.isfinite(a)):
                raise ValueError(f"grasp row {i}: column {col!r} is not a finite {size or ''}-vector: {v!r}".replace(" -", " "))
            if col.startswith(("object_quat", "root_quat")) and np.linalg.norm(a) < 1e-9:
                raise ValueError(f"grasp row {i}: column {col!r} is a zero quaternion")


class _Objects:
    """The objects index, and the per-(object, scale) arrays the metrics need, loaded on demand."""
    def __init__(self, workdir: Path, rows: list[dict[str, Any]] | None = None):
        import pyarrow.parquet as pq


        self.workdir = workdir
        self.path = paths.work_path(workdir, paths.OBJECTS_INDEX)
        if rows is None:
            if not self.path.is_file():
                raise FileNotFoundError(f"{self.path}: objects index not found (build the assets first)")
            rows = pq.read_table(self.path).to_pylist()
        else:
            self.path = "the given object rows"
        self.rows = {(r["object_id"], round(float(r["scale_m"]), 9)): r for r in rows}
        self.scales: dict[str, list[float]] = {}
        for r in rows:
            self.scales.setdefault(r["object_id"], []).append(float(r["scale_m"]))
        self._cache: dict[tuple, dict[str, Any]] = {}

    def row(self, object_id: str, scale_m: float, where: str) -> dict[str, Any]:
        key = (object_id, round(float(scale_m), 9))
        if key not in self.rows:
            if object_id not in self.scales:
                raise ValueError(f"{where}: object {object_id!r} is not in {self.path}")
            raise ValueError(f"{where}: object {object_id!r} has no scale {scale_m} in {self.path} "
                             f"(scales: {sorted(self.scales[object_id])})")
        return self.rows[key]

    def get(self, object_id: str, scale_m: float, where: str) -> dict[str, Any]:
        r = self.row(object_id, scale_m, where)
        key = (object_id, round(float(scale_m), 9))
        if key not in self._cache:

            s = float(r["scale_m"])
            cloud = np.load(self.workdir / r["points_path"]).astype(np.float64)
            if cloud.ndim != 2 or cloud.shape[0] == 0 or cloud.shape[1] < 6:
                raise ValueError(f"{where}: object {object_id!r}: no surface points in "
                                 f"{self.workdir / r['points_path']} (shape {cloud.shape}, expected (N, 6))")
            parts = [v * s for v in load_convex_parts(self.workdir / r["coacd_dir"])]
            if not parts:
                raise ValueError(f"{where}: object {object_id!r}: no convex parts in {self.workdir / r['coacd_dir']}")
            self._cache = {key: {
                "points_obj_m": cloud[:, :3] * s, "normals_obj": cloud[:, 3:6],
                "parts_obj_m": parts, "com_obj_m": np.asarray(r["center_of_mass_obj"], np.float64),
            }}  # keep one object: grasps are processed grouped by object
        return self._cache[key]


def evaluate_grasps(grasps: pa.Table | pd.DataFrame, workdir: str | Path, cfg: dict, simulate: bool = True,
                    limit: int | None = None, object_rows: list[dict[str, Any]] | None = None,
                    backend: str = DEFAULT_BACKEND,
                    engine_options: Mapping[str, Mapping[str, Any]] | None = None) -> tuple[pd.DataFrame, dict[str, Any]]:
    """All metrics for every grasp (or the first ``limit``); the grasp test on the physics backend
    ``backend``, made with its entry of ``engine_options`` (:func:`dexdata.physics.engine_options`).

    Objects are looked up in the work folder's objects index, or in ``object_rows`` (dicts with
    the index's ``object_id``, ``scale_m``, ``points_path``, ``coacd_dir`` and
    ``center_of_mass_obj``; paths relative to ``workdir``) when given.

    Returns the grasps (a DataFrame, input columns kept) with the :data:`METRIC_FIELDS` columns
    added, and the summary: ``{"num_grasps", "simulated", "hands": {hand: {...}}}`` (see the
    module docstring for the per-hand keys; SR keys are None when not simulated).
    """
    workdir = Path(workdir)
    df, joint_names = _as_frame(grasps)
    if limit is not None:
        df = df.iloc[: int(limit)].reset_index(drop=True)
    check_grasps(df)
    objects = _Objects(workdir, object_rows)
    mcfg = dict(cfg.get("metrics") or {})
    sim_params = SimParams.from_config(dict((cfg.get("objects") or {}).get("sim") or {}))
    test_params = SimTestParams.from_config(dict(mcfg.get("sim_test") or {}))

    n = len(df)
    hold_dirs: list[list[bool] | None] = [None] * n
    all6: list[bool | None] = [None] * n
    any_: list[bool | None] = [None] * n
    q1s = np.zeros(n)
    ncontacts = np.zeros(n, dtype=np.int32)
    pens = np.zeros(n)
    sim_seconds: dict[str, list[float]] = {}
    joint_q: dict[str, np.ndarray] = {}
    limits: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    for hand, hand_rows in df.groupby("hand", sort=True):
        model_dir = paths.work_path(workdir, paths.HAND_MODEL_DIR, hand=str(hand))
        if not (model_dir / "model.json").is_file():
            raise ValueError(f"grasp rows of hand {hand!r}: no hand model at {model_dir} (build the hand assets first)")
        _, model, _ = load_model_dir(model_dir)
        geometry = penetration.HandGeometry(model)
        kin = geometry.kin
        order = _joint_order(hand, kin.actuated_names, joint_names, df.loc[hand_rows.index, "joint_pos_rad"])
        tests: list[tuple[int, GraspTestItem]] = []  # (row, grasp test), tested per hand in one batch
        lo, hi = kin.joint_limits()
        limits[hand] = (lo.numpy(), hi.numpy())
        qs = []
        rows = hand_rows.sort_values(["object_id", "scale_m"], kind="stable")
        for i, r in rows.iterrows():
            where = f"grasp row {i}"
            obj = objects.get(r["object_id"], r["scale_m"], where)
            q = np.asarray(r["joint_pos_rad"], np.float64)[order]
            qs.append((i, q))
            obj_world = _transform(r["object_pos_world_m"], r["object_quat_wxyz_world"])
            root_world = _transform(r["root_pos_world_m"], r["root_quat_wxyz_world"])
            rot, pos = obj_world[:3, :3], obj_world[:3, 3]
            pts_w = obj["points_obj_m"] @ rot.T + pos
            nrm_w = obj["normals_obj"] @ rot.T
            com_w = rot @ obj["com_obj_m"] + pos
            poses = geometry.link_poses(q, root_world)
            pens[i] = penetration.max_penetration_m(geometry, poses, pts_w)
            q1s[i], ncontacts[i] = q1m.grasp_q1(geometry, poses, pts_w, nrm_w, com_w)
            if simulate:
                tests.append((i, GraspTestItem(root_world, q, obj_world, obj["parts_obj_m"],
                                               (r["object_id"], round(float(r["scale_m"]), 9)))))
        if simulate:
            results = make_backend(backend, engine_options).grasp_tests(model_dir, [t for _, t in tests], test_params, sim_params)
            for (i, _), res in zip(tests, results):
                hold_dirs[i] = [bool(h) for h in res.holds]
                all6[i], any_[i] = res.success_all6, res.success_any
                sim_seconds.setdefault(hand, []).append(res.seconds)
        qs.sort(key=lambda t: t[0])
        joint_q[hand] = np.stack([q for _, q in qs]) if qs else np.zeros((0, kin.num_actuated))

    out = df.copy()
    out["sim_hold_dirs"] = hold_dirs
    out["sim_success_all6"] = pd.array(all6, dtype="boolean")
    out["sim_success_any"] = pd.array(any_, dtype="boolean")
    out["q1"] = q1s
    out["q1_contacts"] = ncontacts
    out["max_penetration_m"] = pens
    summary = summarize(out, joint_q, limits, sim_seconds, simulated=simulate)
    return out, summary


def _joint_order(hand: str, actuated: list[str], joint_names: dict[str, list[str]] | None, column) -> np.ndarray:
    """Indices that reorder a row's joint values into the model's actuated order."""
    lengths = {len(v) for v in column}
    if lengths != {len(actuated)} and (joint_names is None or hand not in joint_names):
        raise ValueError(f"hand {hand!r}: joint_pos_rad has {sorted(lengths)} values per row, the model has "
                         f"{len(actuated)} actuated joints {actuated}")
    if joint_names is None or hand not in joint_names:
        return np.arange(len(actuated))
    names = list(joint_names[hand])
    missing = [a for a in actuated if a not in names]
    if missing:
        raise ValueError(f"hand {hand!r}: the table's joint names lack the actuated joints {missing}")
    if lengths != {len(names)}:
        raise ValueError(f"hand {hand!r}: joint_pos_rad has {sorted(lengths)} values per row, the metadata "
                         f"names {len(names)} joints")
    return np.array([names.index(a) for a in actuated], dtype=np.int64)


def summarize(per_grasp: pd.DataFrame, joint_q: dict[str, np.ndarray],
              limits: dict[str, tuple[np.ndarray, np.ndarray]], sim_seconds: dict[str, list[float]],
              simulated: bool) -> dict[str, Any]:
    """The per-hand summary dict of :func:`evaluate_grasps` (see the module docstring)."""
    hands: dict[str, Any] = {}
    for hand, g in per_grasp.groupby("hand", sort=True):
        pen = g["max_penetration_m"].to_numpy(np.float64)
        ok_pen = pen < PENETRATION_LIMIT_M
        q1 = g["q1"].to_numpy(np.float64)
        lo, hi = limits[hand]
        h10k = entropy.entropy_summary(joint_q[hand], lo, hi, entropy.ENTROPY_BINS)
        h100 = entropy.entropy_summary(joint_q[hand], lo, hi, entropy.COARSE_BINS)
        s: dict[str, Any] = {
            "num_grasps": int(len(g)),
            "sr_all6": None, "sr_any": None, "sim_all6": None, "sim_any": None,
            "q1_mean": float(q1.mean()) if len(q1) else 0.0,
            "q1_valid_mean": float(np.where(ok_pen, q1, 0.0).mean()) if len(q1) else 0.0,
            "pen_mean_mm": float(pen.mean() * 1e3) if len(pen) else 0.0,
            "pen_max_mm": float(pen.max() * 1e3) if len(pen) else 0.0,
            "pen_ok_rate": float(ok_pen.mean()) if len(pen) else 0.0,
            "h_mean": h10k[0], "h_std": h10k[1], "h_mean_100": h100[0], "h_std_100": h100[1],
            "sim_ms_per_grasp": None,
        }
        if simulated and len(g):
            a6 = g["sim_success_all6"].to_numpy(dtype=bool)
            an = g["sim_success_any"].to_numpy(dtype=bool)
            s.update(sr_all6=float((a6 & ok_pen).mean()), sr_any=float((an & ok_pen).mean()),
                     sim_all6=float(a6.mean()), sim_any=float(an.mean()),
                     sim_ms_per_grasp=float(np.mean(sim_seconds.get(hand, [0.0])) * 1e3))
        hands[str(hand)] = s
    return {"num_grasps": int(len(per_grasp)), "simulated": bool(simulated), "hands": hands}


def with_metrics(table: pa.Table, per_grasp: pd.DataFrame) -> pa.Table:
    """``table`` (the first ``len(per_grasp)`` rows) with the metric columns appended, metadata kept."""
    t = table.slice(0, len(per_grasp))
    for f in METRIC_FIELDS:
        vals = per_grasp[f.name].tolist()
        vals = [None if (v is pd.NA) else v for v in vals]
        if f.name in t.schema.names:
            t = t.drop_columns([f.name])
        t = t.append_column(f, pa.array(vals, type=f.type))
    return t.replace_schema_metadata(table.schema.metadata)


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a fixed-width text table, one line per hand."""
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f}"

    head = (f"{'hand':<10} {'grasps':>6} {'SR6 %':>6} {'SRany %':>7} {'Q1':>6} {'Q1val':>6} "
            f"{'pen mm':>7} {'penmax':>7} {'H(1e4)':>6} {'Hstd':>5} {'H(100)':>6} {'Hstd':>5} {'ms/sim':>7}")
    lines = [head, "-" * len(head)]
    for hand, s in summary["hands"].items():
        ms = "-" if s["sim_ms_per_grasp"] is None else f"{s['sim_ms_per_grasp']:.0f}"
        lines.append(
            f"{hand:<10} {s['num_grasps']:>6} {pct(s['sr_all6']):>6} {pct(s['sr_any']):>7} {s['q1_mean']:>6.3f} "
            f"{s['q1_valid_mean']:>6.3f} {s['pen_mean_mm']:>7.2f} {s['pen_max_mm']:>7.2f} {s['h_mean']:>6.2f} "
            f"{s['h_std']:>5.2f} {s['h_mean_100']:>6.2f} {s['h_std_100']:>5.2f} {ms:>7}")
    return "\n".join(lines)


def summary_json(summary: dict[str, Any]) -> str:
    return json.dumps(summary, indent=2, sort_keys=True)


__all__ = ["METRIC_FIELDS", "PENETRATION_LIMIT_M", "evaluate_grasps", "summarize", "with_metrics",
           "format_summary", "check_grasps"]
