"""The asset stage's tables: accepted (object, scale) items, rejects, and all stable poses."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.assets import schema
from dexdata.io import write_parquet
from dexdata.objects.folders import MESH_FILE, POINTS_FILE, POSES_FILE, load_unit_mesh, read_status
from dexdata.objects.geometry import min_thickness
from dexdata.objects.repair import mass_properties


SPLITS = ("train", "test")


def split_of(object_id: str, test_fraction: float, forced_splits: dict[str, str] | None = None) -> str:
    """``train`` or ``test``: the object's forced split (its source's ``split``) where it has one,
    else from the object id alone (blake2b), so splits never drift."""
    forced = (forced_splits or {}).get(object_id)
    if forced is not None:
        if forced not in SPLITS:
            raise ValueError(f"object {object_id!r}: forced split {forced!r} is not one of {list(SPLITS)}")
        return forced
    h = int.from_bytes(hashlib.blake2b(object_id.encode(), digest_size=8).digest(), "little")
    return "test" if (h / 2**64) < test_fraction else "train"


def _rel(path: Path, workdir: Path) -> str:
    try:
        return str(path.resolve().relative_to(workdir.resolve()))
    except ValueError:
        return str(path)


def _repair_record(prep: dict[str, Any]) -> dict[str, Any]:
    """The objects table's record of what prepare changed, from its status (prepare.json); null
    where the prepared folder predates that record (objects schema 1.1)."""
    rep, norm = prep.get("repair", {}), prep.get("normalisation", {})

    def get(d: dict[str, Any], key: str, kind: Any) -> Any:
        value = d.get(key)
        if value is None:
            return None
        return [float(x) for x in value] if kind is list else kind(value)

    return {
        "num_bodies": get(rep, "num_bodies", int), "num_source_files": get(prep, "num_source_files", int),
        "source_radius": get(norm, "source_radius", float), "source_extent": get(norm, "source_extent", list),
        "recentre_offset": get(norm, "recentre_offset", list), "normalise_scale": get(norm, "scale", float),
        "source_faces": get(rep, "n_faces_in", int), "vertices_merged": get(rep, "merged_vertices", int),
        "degenerate_faces_collapsed": get(rep, "degenerate_faces_collapsed", int),
        "faces_dropped": get(rep, "removed_faces", int), "nonmanifold_edges": get(rep, "nonmanifold_edges", int),
        "nonmanifold_faces_dropped": get(rep, "nonmanifold_faces_dropped", int),
        "faces_flipped": get(rep, "faces_flipped", int), "hole_faces_added": get(rep, "hole_faces_added", int),
        "remesh_reason": get(rep, "remesh_reason", str), "decimated": get(rep, "decimated", bool),
    }


def build_index(
    object_dirs: list[str | Path], workdir: str | Path, scales_m: list[float], test_fraction: float,
    density_kg_m3: float, objects_out: str | Path, rejects_out: str | Path, poses_out: str | Path,
    min_thickness_m: float = 0.0, skipped: dict[str, dict[str, str]] | None = None,
    forced_splits: dict[str, str] | None = None,
) -> dict[str, int]:
    """Read every object's step folders and write the three tables (atomically).

    ``skipped``: the sources' entries that are not objects (source path -> object_id, reason; see
    :func:`dexdata.objects.sources.enumerate_sources`), each a reject row of stage ``source``. An
    (object, scale) thinner than ``min_thickness_m`` (oriented bounding box) is a reject of stage
    ``thickness``. ``forced_splits``: object id -> ``train`` | ``test`` for the objects of sources
    that set ``split`` (:attr:`dexdata.objects.sources.Enumeration.forced_splits`); the others are
    split by their id and ``test_fraction``.

    Returns counts: objects, accepted items, rejects.
    """
    workdir = Path(workdir)
    items: list[dict[str, Any]] = []
    rejects: list[dict[str, Any]] = [
        {"object_id": e["object_id"], "scale_m": None, "source": src, "stage": "source", "reason": e["reason"]}
        for src, e in sorted((skipped or {}).items())
    ]
    pose_tables: list[pa.Table] = []
    for obj_dir in sorted(Path(d) for d in object_dirs):
        prep = read_status(obj_dir / "prepared", "prepared")
        spec = prep["spec"]
        object_id = prep["object_id"]
        base = {"object_id": object_id, "source": spec["source"]}
        statuses = [("prepared", prep)]
        statuses += [(s, read_status(obj_dir / s, s)) for s in ("coacd", "points", "stable")]
        bad = next((st for _, st in statuses if st["status"] == "rejected"), None)
        if bad is not None:
            rejects.append({**base, "scale_m": None, "stage": bad["stage"], "reason": bad["reason"]})
            continue
        coacd = statuses[1][1]
        poses = pq.read_table(obj_dir / "stable" / POSES_FILE)
        pose_tables.append(poses)
        mesh = load_unit_mesh(obj_dir / "prepared")
        split = split_of(object_id, test_fraction, forced_splits)
        stable_col = poses.column("stable").to_pylist()
        scale_col = poses.column("scale_m").to_pylist()
        thickness_unit = min_thickness(mesh)
        record = _repair_record(prep)
        for scale in scales_m:
            thickness_m = thickness_unit * float(scale)
            if thickness_m < min_thickness_m:
                rejects.append({**base, "scale_m": float(scale), "stage": "thickness", "reason": (
                    f"too thin to grasp: {thickness_m * 1000:.3g} mm across its thinnest direction at "
                    f"scale {scale:g} m (oriented bounding box; objects.min_thickness_m = "
                    f"{min_thickness_m * 1000:g} mm)")})
                continue
            n_stable = sum(1 for s, ok in zip(scale_col, stable_col) if s == scale and ok)
            if n_stable == 0:
                n_cand = sum(1 for s in scale_col if s == scale)
                reason = (f"no stable resting pose on the table ({n_cand} candidate(s) checked in SAPIEN)"
                          if n_cand else "no resting pose candidate (e.g. a sphere: it rolls)")
                rejects.append({**base, "scale_m": float(scale), "stage": "stable_poses", "reason": reason})
                continue
            mp = mass_properties(mesh, float(scale), density_kg_m3)
            items.append({
                "object_id": object_id, "scale_m": float(scale), "source_type": spec["source_type"],
                "source": spec["source"], "split": split, "remeshed": bool(prep.get("remeshed", False)),
                "mesh_path": _rel(obj_dir / "prepared" / MESH_FILE, workdir),
                "coacd_dir": _rel(obj_dir / "coacd", workdir),
                "num_convex_parts": int(coacd["num_parts"]),
                "points_path": _rel(obj_dir / "points" / POINTS_FILE, workdir),
                "num_vertices": int(prep["num_vertices"]), "num_faces": int(prep["num_faces"]),
                "volume_m3": float(mp["volume_m3"]), "mass_kg": float(mp["mass_kg"]),
                "center_of_mass_obj": [float(v) for v in mp["center_of_mass"]],
                "inertia_obj": [float(v) for v in mp["inertia"].reshape(-1)] if hasattr(mp["inertia"], "reshape")
                else [float(v) for row in mp["inertia"] for v in row],
                "bbox_extent_m": [float(v) * scale for v in prep["bbox_extent_unit"]],
                "num_stable_poses": n_stable, "min_thickness_m": thickness_m, **record,
            })
    write_parquet(objects_out, schema.to_table(items, schema.OBJECTS))
    write_parquet(rejects_out, schema.to_table(rejects, schema.REJECTS))
    poses = (pa.concat_tables(pose_tables) if pose_tables
             else schema.STABLE_POSES.empty_table())
    poses = poses.replace_schema_metadata(schema.STABLE_POSES.metadata)
    write_parquet(poses_out, poses)
    return {"objects": len(object_dirs), "items": len(items), "rejects": len(rejects)}
