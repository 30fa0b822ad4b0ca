"""The hands table (``assets/hands.parquet``) and the hand rejects table, from the built hand
folders: the ``index_hands`` job (``python -m dexdata.hands index``). Apart from
:mod:`dexdata.hands.stage`, whose model, sphere and contact steps need torch and warp: this one
reads tables and JSON only."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq

from dexdata.hands import schema
from dexdata.hands.folders import CONTACTS_FILE, FIT_REPORT_FILE, MODEL_JSON, SPHERES_FILE
from dexdata.io import read_json, write_parquet


def build_hands_index(hands: list[str], licenses: dict[str, str], model_dirs: list[Path],
                      spheres_dirs: list[Path], contacts_dirs: list[Path], out: str | Path,
                      rejected: dict[str, dict[str, str]] | None = None,
                      rejects_out: str | Path | None = None) -> int:
    """``hands.parquet``, one row per built hand; and ``rejects_out`` (when given), one row per hand
    of ``rejected`` (hand -> {description, reason}: the hands ``hands.on_invalid: skip`` left out)."""
    rows = []
    for hand, mdir, sdir, cdir in zip(hands, model_dirs, spheres_dirs, contacts_dirs):
        info = read_json(Path(mdir) / MODEL_JSON)
        report = pq.read_table(Path(sdir) / FIT_REPORT_FILE).to_pandas()
        n_spheres = pq.read_metadata(Path(sdir) / SPHERES_FILE).num_rows
        n_contacts = pq.read_metadata(Path(cdir) / CONTACTS_FILE).num_rows
        rows.append({
            "hand": hand, "description": info["source_path"], "num_dof": info["num_dof"],
            "num_joints": len(info["joints"]), "num_links": len(info["links"]),
            "num_spheres": int(n_spheres), "num_contacts": int(n_contacts),
            "min_coverage": float(report["coverage"].min()) if len(report) else 0.0,
            "max_overshoot_m": float(report["overshoot_p95_m"].max()) if len(report) else 0.0,
            "license": licenses.get(hand, ""),
        })
    write_parquet(out, schema.to_table(rows, schema.HANDS))
    if rejects_out is not None:
        write_parquet(rejects_out, schema.to_table([
            {"hand": h, "description": str(r.get("description", "")), "stage": "validate",
             "reason": str(r.get("reason", ""))} for h, r in sorted((rejected or {}).items())
        ], schema.HAND_REJECTS))
    return len(rows)
