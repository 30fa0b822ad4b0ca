"""The hand steps of the asset stage; each writes one step folder atomically.

- :func:`build_hand_model`: parse the description, write simulation URDFs and ``model.json``;
- :func:`build_hand_spheres`: fit collision spheres per link, with a fit report and a picture;
- :func:`build_hand_contacts`: contact candidates on the palmar surfaces.

"Palmar" is found automatically from the kinematics: the hand's *closing motion* moves every
revolute joint towards the larger side of its range (``sign(lower + upper)``; joints with a
symmetric range, such as abduction joints, stay still). A finger link's palmar surface is where
the outward normal agrees with the velocity that closing motion gives the surface (its
instantaneous rotation axis and a point on it are computed from two FK evaluations); the palm's
palmar direction is the mean closing velocity of the non-thumb fingertips, in the palm frame.
The reference configuration is 0 clipped into the joint limits (a flat, open hand for the
supported hands).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dexdata.errors import HandDescriptionError
from dexdata.hands import schema
from dexdata.hands.contacts import contact_candidates
from dexdata.hands.derived import finger_links, link_motion_screws, palm_direction, reference_configuration
from dexdata.hands.model import joint_by_name, link_collision_mesh, link_names
from dexdata.hands.registry import load_hand
from dexdata.io import atomic_dir, write_json, write_parquet
from dexdata.seeding import make_rng
from dexdata.hands.folders import (
    CONTACTS_FILE, FIT_REPORT_FILE, FIT_REPORT_MD, MODEL_JSON, SIM_FLOATING_URDF, SIM_URDF, SPHERES_FILE, SPHERES_PNG,
    load_model_dir, spec_from_entry,
)
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import movable_joints, resolve_mimic
from dexdata.hands.report import plot_hand_spheres, write_fit_report_md
from dexdata.hands.sim_urdf import write_sim_urdf
from dexdata.hands.spheres import fit_hand_spheres
from dexdata.hands.validate import massless_links, physical_problems

log = logging.getLogger(__name__)


# -- model --------------------------------------------------------------------------------------
def build_hand_model(name: str, entry: dict[str, Any], base_dir: str | Path, out_dir: str | Path) -> dict[str, Any]:
    """Parse and check the hand (:mod:`dexdata.hands.validate`, which the config check also runs);
    write ``sim.urdf``, ``sim_floating.urdf`` and ``model.json`` (with the check's warnings and the
    massless frame links that ``sim.urdf`` gives a default mass)."""
    t0 = time.perf_counter()
    spec = spec_from_entry(name, entry, base_dir)
    model = load_hand(spec)
    errors, warnings = physical_problems(model)
    if errors:
        prefix = f"{model.source_path}: "
        raise HandDescriptionError(model.source_path, "; ".join(e.removeprefix(prefix) for e in errors))
    for w in warnings:
        log.warning("hand %s: %s", name, w)
    with atomic_dir(out_dir) as tmp:
        write_sim_urdf(model, tmp / SIM_URDF, floating=False)
        write_sim_urdf(model, tmp / SIM_FLOATING_URDF, floating=True)
        joints = joint_by_name(model)
        info = {
            "name": name, "entry": entry, "base_dir": str(base_dir), "source_path": model.source_path,
            "root_link": model.root_link, "links": link_names(model),
            "actuated": [{"name": a, "lower": joints[a].lower, "upper": joints[a].upper} for a in model.actuated],
            "joints": [
                {"name": j.name, "kind": j.kind, "parent": j.parent, "child": j.child,
                 "lower": j.lower, "upper": j.upper,
                 "locked": model.locked.get(j.name),
                 "mimic": None if j.name in model.locked else dict(zip(("source", "multiplier", "offset"),
                                                                       resolve_mimic(model, j.name)))}
                for j in movable_joints(model)
            ],
            "num_dof": len(model.actuated),
            "massless_links": massless_links(model),
            "warnings": warnings,
            "floating_root_joints": ["root_x", "root_y", "root_z", "root_rx", "root_ry", "root_rz"],
            "seconds": round(time.perf_counter() - t0, 3),
        }
        write_json(tmp / MODEL_JSON, info)
    return {"hand": name, "num_dof": info["num_dof"], "num_links": len(info["links"])}


# -- spheres ------------------------------------------------------------------------------------
def build_hand_spheres(model_dir: str | Path, spheres_cfg: dict[str, Any], seed: int,
                       out_dir: str | Path) -> dict[str, Any]:
    """Fit spheres to every link with geometry; write the tables, a Markdown report and a PNG."""
    spec, model, info = load_model_dir(model_dir)
    meshes = {n: link_collision_mesh(model, n) for n in link_names(model)}
    meshes = {n: m for n, m in meshes.items() if len(m.faces)}
    rng = make_rng(seed, "spheres", spec.name)
    spheres_df, report_df = fit_hand_spheres(
        meshes, int(spheres_cfg["per_link"]), rng, max_per_link=int(spheres_cfg["max_per_link"]),
        tol_m=float(spheres_cfg["tolerance_m"]), coverage_target=float(spheres_cfg["coverage_target"]),
        n_samples=int(spheres_cfg["surface_samples"]),
    )
    spheres_tab = schema.to_table({
        "link": spheres_df["link"].tolist(),
        "sphere_index": spheres_df["sphere_index"].astype("int32").tolist(),
        "center_link_m": spheres_df[["center_x_m", "center_y_m", "center_z_m"]].to_numpy().tolist(),
        "radius_m": spheres_df["radius_m"].astype(float).tolist(),
    }, schema.HAND_SPHERES)
    report_tab = schema.to_table({
        "link": report_df["link"].tolist(),
        "num_spheres": report_df["n_spheres"].astype("int32").tolist(),
        "coverage": report_df["coverage"].astype(float).tolist(),
        "overshoot_p95_m": report_df["overshoot_p95_m"].astype(float).tolist(),
        "overshoot_max_m": report_df["overshoot_max_m"].astype(float).tolist(),
        "meets_target": report_df["meets_target"].astype(bool).tolist(),
    }, schema.HAND_FIT_REPORT)
    # picture at the reference configuration
    kin = HandKinematics(model, dtype=torch.float64)
    poses = kin.link_poses(reference_configuration(kin))[0].numpy()
    index = {n: i for i, n in enumerate(kin.link_names)}
    meshes_world = {n: m.copy().apply_transform(poses[index[n]]) for n, m in meshes.items()}
    centers_link = spheres_df[["center_x_m", "center_y_m", "center_z_m"]].to_numpy()
    rot = np.stack([poses[index[n]][:3, :3] for n in spheres_df["link"]]) if len(spheres_df) else np.zeros((0, 3, 3))
    pos = np.stack([poses[index[n]][:3, 3] for n in spheres_df["link"]]) if len(spheres_df) else np.zeros((0, 3))
    centers_world = np.einsum("kij,kj->ki", rot, centers_link) + pos
    with atomic_dir(out_dir) as tmp:
        write_parquet(tmp / SPHERES_FILE, spheres_tab)
        write_parquet(tmp / FIT_REPORT_FILE, report_tab)
        write_fit_report_md(report_df, tmp / FIT_REPORT_MD, spec.name,
                            coverage_target=float(spheres_cfg["coverage_target"]),
                            tol_m=float(spheres_cfg["tolerance_m"]))
        plot_hand_spheres(meshes_world, (centers_world, spheres_df["radius_m"].to_numpy(),
                                         spheres_df["link"].tolist()),
                          tmp / SPHERES_PNG, f"{spec.name}: {len(spheres_df)} spheres")
    return {"hand": spec.name, "num_spheres": int(len(spheres_df)),
            "min_coverage": float(report_df["coverage"].min()),
            "max_overshoot_m": float(report_df["overshoot_p95_m"].max()),
            "links_missing_target": report_df.loc[~report_df["meets_target"], "link"].tolist()}


# -- contacts -----------------------------------------------------------------------------------
def build_hand_contacts(model_dir: str | Path, contacts_cfg: dict[str, Any], seed: int,
                        out_dir: str | Path) -> dict[str, Any]:
    """Contact candidates on the palmar surfaces of the finger links and the palm."""
    spec, model, _ = load_model_dir(model_dir)
    screws = link_motion_screws(model)
    rng = make_rng(seed, "contacts", spec.name)
    per_link: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    skipped: dict[str, str] = {}
    for link in finger_links(model, spec):
        mesh = link_collision_mesh(model, link)
        axis, point, speed = screws[link]
        if not len(mesh.faces):
            skipped[link] = "no collision geometry"
            continue
        if speed == 0.0:
            skipped[link] = "does not move when the hand closes"
            continue
        pts, nrm = contact_candidates(mesh, axis, point, rng, n_points=int(contacts_cfg["per_link"]),
                                      min_cos=float(contacts_cfg["min_cos"]))
        if len(pts):
            per_link[link] = (pts, nrm)
        else:
            skipped[link] = "no surface faces the closing motion"
    if int(contacts_cfg["palm"]) > 0:
        mesh = link_collision_mesh(model, spec.palm_link)
        if len(mesh.faces):
            pts, nrm = contact_candidates(mesh, None, None, rng, n_points=int(contacts_cfg["palm"]),
                                          palmar_dir_link=palm_direction(model, spec),
                                          min_cos=float(contacts_cfg["min_cos"]))
            if len(pts):
                per_link[spec.palm_link] = (pts, nrm)
    rows: dict[str, list] = {"link": [], "point_index": [], "point_link_m": [], "normal_link": []}
    for link in [n for n in link_names(model) if n in per_link]:
        pts, nrm = per_link[link]
        for i, (p, n) in enumerate(zip(pts, nrm)):
            rows["link"].append(link)
            rows["point_index"].append(i)
            rows["point_link_m"].append([float(v) for v in p])
            rows["normal_link"].append([float(v) for v in n])
    table = schema.to_table(rows, schema.HAND_CONTACTS)
    missing_tips = [t for t in spec.fingertips if t not in per_link and t in skipped]
    with atomic_dir(out_dir) as tmp:
        write_parquet(tmp / CONTACTS_FILE, table)
        write_json(tmp / "contacts.json", {
            "hand": spec.name, "num_contacts": table.num_rows,
            "per_link": {k: int(len(v[0])) for k, v in per_link.items()}, "skipped_links": skipped,
            "fingertips_without_contacts": missing_tips,
        })
    return {"hand": spec.name, "num_contacts": table.num_rows, "links": len(per_link)}

