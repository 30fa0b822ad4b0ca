"""Reading an articulated-object folder back: the validated ``articulation.json``, the URDF's links and
joints (through :func:`dexdata.urdf.read_urdf`, the one URDF reader), the in-memory object.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from dexdata.objects.articulated.model import (
    ARTICULATION_JSON, MOVABLE_TYPES, SCHEMA_VERSION, ArticulatedJoint, ArticulatedLink,
    ArticulatedObject, plain_mesh,
)
from dexdata.io import read_json
from dexdata.urdf import UrdfLink, read_urdf


def read_object_urdf(urdf: Path) -> tuple[dict[str, UrdfLink], list[ArticulatedJoint], str]:
    """Links (by name, file order), joints (file order) and the root link of an articulated
    object's URDF (ours or PartNet-Mobility's), read by :func:`dexdata.urdf.read_urdf` (mesh files
    are resolved when they are used; visual shapes are read). A revolute / prismatic joint without
    ``<limit>`` has range [0, 0]; continuous and fixed joints have none. Raises DescriptionError
    naming the file."""
    tree = read_urdf(urdf, check_meshes=False, read_visuals=True)
    joints = []
    for j in tree.joints:
        lower = upper = None
        if j.type in MOVABLE_TYPES:
            lower, upper = j.limit if j.limit is not None else (0.0, 0.0)
        axis = j.axis if j.axis is not None else np.array([1.0, 0.0, 0.0])
        joints.append(ArticulatedJoint(j.name, j.type, j.parent, j.child, j.origin_parent, axis, lower, upper))
    return tree.links, joints, tree.root_link


_REQUIRED_INTERACTABLE = ("link", "joint", "type", "unit", "axis_obj", "origin_obj_m", "lower", "upper", "closed",
                          "open_target", "opening_sign", "handle_pos_obj_m", "handle_source", "damping",
                          "friction_coef")


def validate_articulation(meta: dict[str, Any]) -> list[str]:
    """Every problem of an ``articulation.json`` content (empty list: valid)."""
    errors = []
    for key in ("schema_version", "family", "seed", "urdf", "root_link", "links", "joints", "interactable",
                "bbox_obj_m", "density_kg_m3", "decomposition"):
        if key not in meta:
            errors.append(f"missing key {key!r}")
    if errors:
        return errors
    if meta["schema_version"] != SCHEMA_VERSION:
        errors.append(f"schema_version {meta['schema_version']} != {SCHEMA_VERSION}")
    inter = meta["interactable"]
    missing = [k for k in _REQUIRED_INTERACTABLE if k not in inter]
    if missing:
        return errors + [f"interactable: missing keys {missing}"]
    if inter["type"] not in MOVABLE_TYPES:
        errors.append(f"interactable type {inter['type']!r} not in {MOVABLE_TYPES}")
    lo, up, closed, target, sign = (inter[k] for k in ("lower", "upper", "closed", "open_target", "opening_sign"))
    if not lo < up:
        errors.append(f"joint range [{lo}, {up}] is empty")
    if not lo <= closed <= up:
        errors.append(f"closed {closed} outside [{lo}, {up}]")
    if not lo <= target <= up:
        errors.append(f"open_target {target} outside [{lo}, {up}]")
    if sign not in (-1, 1):
        errors.append(f"opening_sign {sign} is not +1 or -1")
    elif not sign * (target - closed) > 0:
        errors.append(f"open_target {target} is not on the opening side ({sign:+d}) of closed {closed}")
    if abs(float(np.linalg.norm(inter["axis_obj"])) - 1.0) > 1e-6:
        errors.append(f"axis_obj {inter['axis_obj']} is not a unit vector")
    link_names = [l["name"] for l in meta["links"]]
    if inter["link"] not in link_names:
        errors.append(f"interactable link {inter['link']!r} not in links {link_names}")
    if inter["joint"] not in [j["name"] for j in meta["joints"]]:
        errors.append(f"interactable joint {inter['joint']!r} not in joints")
    if meta["root_link"] != (link_names[0] if link_names else None):
        errors.append(f"root_link {meta['root_link']!r} is not the first link")
    return errors


def read_articulation(folder: str | Path) -> dict[str, Any]:
    """The validated ``articulation.json`` of an articulated-object folder.

    Raises:
        FileNotFoundError: no folder, no articulation.json, or a file it lists is missing.
        ValueError: the metadata is invalid (every problem in one message).
    """
    folder = Path(folder)
    path = folder / ARTICULATION_JSON
    if not path.is_file():
        raise FileNotFoundError(f"{path}: articulated-object metadata not found")
    meta = read_json(path)
    errors = validate_articulation(meta)
    if errors:
        raise ValueError(f"{path}: invalid articulation metadata: " + "; ".join(errors))
    files = [meta["urdf"]] + [f for l in meta["links"] for f in ([l["mesh"]] if l["mesh"] else []) + l["convex_parts"]]
    missing = [f for f in files if not (folder / f).is_file()]
    if missing:
        raise FileNotFoundError(f"{path}: files listed but missing: {missing}")
    return meta


def read_object(folder: Path) -> tuple[ArticulatedObject, dict[str, Any]]:
    """The in-memory object of a written folder (link meshes, kinematics, metadata)."""
    meta = read_articulation(folder)
    _, joints, _ = read_object_urdf(folder / meta["urdf"])
    initial = {j["name"]: j["initial"] for j in meta["joints"]}
    joints = [replace(j, initial=float(initial[j.name])) for j in joints]
    links = []
    for l in meta["links"]:
        mesh = None
        if l["mesh"]:
            loaded = trimesh.load(folder / l["mesh"], force="mesh", process=False)
            mesh = plain_mesh(loaded.vertices, loaded.faces)
        parts = [trimesh.load(folder / p, force="mesh", process=False) for p in l["convex_parts"]]
        links.append(ArticulatedLink(l["name"], mesh, [plain_mesh(p.vertices, p.faces) for p in parts],
                                     geometry=l["geometry"], convex_method=l["convex_method"]))
    inter = meta["interactable"]
    obj = ArticulatedObject(
        family=meta["family"], seed=meta["seed"], params=meta["params"], links=links, joints=joints,
        interactable_joint=inter["joint"], closed=float(inter["closed"]), opening_sign=int(inter["opening_sign"]),
        open_target=float(inter["open_target"]), handle_pos_obj_m=np.asarray(inter["handle_pos_obj_m"], np.float64),
        handle_source=inter["handle_source"], source=meta.get("source"),
    )
    return obj, meta
