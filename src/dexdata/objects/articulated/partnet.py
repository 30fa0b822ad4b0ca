"""PartNet-Mobility ingest: a ``mobility.urdf`` folder -> the articulated-object layout.

The URDF is read by :func:`dexdata.urdf.read_urdf` (its ``package://`` rule and checks; visual tags
allowed); every link's collision geometry (its visual geometry if it has none) is merged, scaled,
repaired into a closed volume (or replaced by its convex hull) and decomposed into convex parts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from dexdata.objects.articulated.decompose import CoacdParams, decompose_all
from dexdata.objects.articulated.model import (
    MOVABLE_TYPES, URDF_FILE, ArticulatedJoint, ArticulatedLink, ArticulatedObject, bbox_obj,
    box_mesh, concat_meshes, convex_hull_mesh, link_poses, opening_target, plain_mesh,
    transformed_mesh, translated_mesh, translation_matrix,
)
from dexdata.errors import AssetError, DescriptionError
from dexdata.objects.articulated.reader import read_object_urdf
from dexdata.objects.articulated.writer import write_object
from dexdata.objects.repair import decimate_mesh, load_mesh, repair_mesh
from dexdata.urdf import UrdfGeom, UrdfLink, resolve_mesh_path


def _geom_mesh(urdf: Path, link: str, g: UrdfGeom) -> trimesh.Trimesh:
    """One geometry element as a mesh in the link frame (input units)."""
    if g.kind == "mesh":
        path = resolve_mesh_path(urdf, g.filename, f"link {link!r}")
        try:
            mesh = load_mesh(path)
        except AssetError as e:
            raise DescriptionError(urdf, f"link {link!r}: mesh {g.filename!r}: {e.reason}") from e
        mesh = plain_mesh(np.asarray(mesh.vertices) * np.asarray(g.scale), mesh.faces)
    elif g.kind == "box":
        size = np.asarray(g.size_m)
        mesh = box_mesh(-0.5 * size, 0.5 * size)
    elif g.kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=g.radius_m, height=g.length_m, sections=24)
    elif g.kind == "capsule":
        mesh = trimesh.creation.capsule(height=g.length_m, radius=g.radius_m)
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=g.radius_m)
    return transformed_mesh(mesh, g.origin_link)


def _link_raw_mesh(urdf: Path, link: UrdfLink) -> tuple[trimesh.Trimesh | None, str]:
    """All collision (else visual) geometry of a link merged into one mesh, and which was used."""
    geoms, source = (link.collisions, "collision") if link.collisions else (link.visuals, "visual")
    if not geoms:
        return None, "none"
    return concat_meshes([_geom_mesh(urdf, link.name, g) for g in geoms]), source


def _closed_and_sign(lower: float, upper: float) -> tuple[float, int]:
    """Closed value and opening direction from a joint range (PartNet-Mobility convention).

    0 is closed when it is in the range (the object is modelled closed), and the joint opens
    towards the far end of the range; otherwise the limit nearer to 0 is closed.
    """
    if lower <= 0.0 <= upper:
        return 0.0, (1 if upper >= -lower else -1)
    if abs(lower) <= abs(upper):
        return float(lower), 1
    return float(upper), -1


def _choose_joint(urdf: Path, joints: Sequence[ArticulatedJoint], joint_name: str | None) -> ArticulatedJoint:
    movable = [j for j in joints if j.type in MOVABLE_TYPES and j.lower < j.upper]
    if joint_name is not None:
        for j in movable:
            if j.name == joint_name:
                return j
        raise ValueError(
            f"{urdf}: joint {joint_name!r} is not a revolute/prismatic joint with a finite range; "
            f"candidates: {[j.name for j in movable]}"
        )
    if not movable:
        raise ValueError(
            f"{urdf}: no movable joint: need a revolute or prismatic joint with lower < upper "
            f"(joints: {[(j.name, j.type) for j in joints]})"
        )
    return movable[0]


def _scaled(joint: ArticulatedJoint, s: float) -> ArticulatedJoint:
    origin = joint.origin_parent.copy()
    origin[:3, 3] *= s
    if joint.type == "prismatic":
        return replace(joint, origin_parent=origin, lower=joint.lower * s, upper=joint.upper * s)
    return replace(joint, origin_parent=origin)


def _initial_values(joints: list[ArticulatedJoint], inter: str, closed: float) -> list[ArticulatedJoint]:
    """The interactable joint at its closed value, the others at 0 clipped into their range."""
    out = []
    for j in joints:
        if j.name == inter:
            q = closed
        elif j.type in MOVABLE_TYPES:
            q = float(np.clip(0.0, j.lower, j.upper))
        else:
            q = 0.0
        out.append(replace(j, initial=q))
    return out


def _repair_link(urdf: Path, name: str, mesh: trimesh.Trimesh, remesh_pitch: float, max_faces: int,
                 min_thickness_m: float) -> tuple[trimesh.Trimesh, str]:
    """A closed volume for one link: repaired, remeshed, or (when that fails) the convex hull."""
    try:
        fixed, report = repair_mesh(mesh, path=urdf, remesh_pitch=remesh_pitch)
    except AssetError:
        return convex_hull_mesh(mesh.vertices, min_thickness_m), "convex_hull"
    if report["remeshed"]:
        fixed, _ = decimate_mesh(fixed, max_faces)
        label = "remeshed"
    elif report["was_watertight"] and not report["filled_holes"] and report["removed_faces"] == 0:
        label = "watertight"
    else:
        label = "repaired"
    return plain_mesh(fixed.vertices, fixed.faces), label


def _descendants(joints: Sequence[ArticulatedJoint], link: str) -> list[str]:
    out, stack = [], [link]
    while stack:
        cur = stack.pop()
        out.append(cur)
        stack += [j.child for j in joints if j.parent == cur]
    return out


def _handle_heuristic(obj: ArticulatedObject) -> np.ndarray:
    """A graspable point on the moving part (its subtree), object frame, initial configuration.

    Revolute: the centre of the surface farthest from the axis (a door's free edge, a lid's front
    edge). Prismatic: the centre of the surface farthest along the opening direction (a drawer's
    front, its handle if it has one). "Farthest" is the outer 5% of the range, over 4000 surface
    samples (fixed sampling seed).
    """
    joint = obj.joint(obj.interactable_joint)
    poses = link_poses(obj.root_link, obj.joints)
    links = {l.name: l for l in obj.links}
    parts = [transformed_mesh(links[n].mesh, poses[n]) for n in _descendants(obj.joints, joint.child)
             if links[n].mesh is not None]
    if not parts:
        raise ValueError(f"moving part of joint {joint.name!r} has no geometry, no handle can be placed")
    moving = concat_meshes(parts)
    pts, _ = trimesh.sample.sample_surface(moving, 4000, seed=0)
    frame = poses[joint.parent] @ joint.origin_parent
    axis, origin = frame[:3, :3] @ joint.axis_joint, frame[:3, 3]
    if joint.type == "prismatic":
        score = (pts - origin) @ (obj.opening_sign * axis)
    else:
        rel = pts - origin
        score = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    keep = score >= score.max() - 0.05 * (score.max() - score.min())
    return pts[keep].mean(axis=0)


def ingest_partnet(folder: str | Path, out_dir: str | Path, *, joint_name: str | None = None,
                   scale: float = 1.0, target_extent_m: float | None = None, decompose: str = "coacd",
                   coacd_params: CoacdParams = CoacdParams(), seed: int = 0, density_kg_m3: float = 600.0,
                   remesh_pitch: float = 0.02, max_faces: int = 5000) -> dict[str, Any]:
    """Turn a PartNet-Mobility style folder into the articulated-object layout.

    Reads ``<folder>/mobility.urdf`` (meshes by paths relative to it; ``package://`` is stripped;
    visual tags allowed). Per link, its collision geometry (its visual geometry if it has no
    collision) is merged, scaled, repaired into a closed volume (or replaced by its convex hull
    when repair fails) and decomposed into convex parts (CoACD, or one hull with
    ``decompose="hull"``). The kinematic tree (links, joint origins, axes, limits) is kept; the
    root is shifted so that the object's bounding box at the closed configuration is centred on
    x = y = 0 with its bottom at z = 0.

    Args:
        folder: the PartNet-Mobility object folder.
        out_dir: the output folder (replaced whole, atomically).
        joint_name: the interactable joint; default the first revolute/prismatic joint (file
            order) with lower < upper.
        scale: metres per input unit (ignored if ``target_extent_m`` is given).
        target_extent_m: rescale so the largest bounding-box side is this long.
        decompose: ``coacd`` or ``hull``.
        coacd_params, seed: CoACD settings and the seed its per-link seeds derive from.
        density_kg_m3: uniform density for link masses and inertias.
        remesh_pitch, max_faces: repair settings (see :func:`dexdata.objects.repair.repair_mesh`).

    Returns:
        The ``articulation.json`` content.

    Raises:
        FileNotFoundError: the folder, its mobility.urdf or a referenced mesh file is missing.
        ValueError: malformed XML or URDF, no movable joint, unknown ``joint_name``, bad mesh.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: PartNet-Mobility folder does not exist")
    urdf = folder / URDF_FILE
    if not urdf.is_file():
        raise FileNotFoundError(f"{urdf}: the folder has no {URDF_FILE}")
    if decompose not in ("coacd", "hull"):
        raise ValueError(f"decompose must be 'coacd' or 'hull', got {decompose!r}")
    links, joints, root = read_object_urdf(urdf)
    inter = _choose_joint(urdf, joints, joint_name)
    closed, sign = _closed_and_sign(inter.lower, inter.upper)
    raw = {l.name: _link_raw_mesh(urdf, l) for l in links.values()}
    if all(m is None for m, _ in raw.values()):
        raise ValueError(f"{urdf}: no link has any geometry")

    joints = _initial_values(joints, inter.name, closed)
    if target_extent_m is not None:
        if not target_extent_m > 0.0:
            raise ValueError(f"target_extent_m must be positive, got {target_extent_m}")
        poses = link_poses(root, joints)
        pts = np.concatenate([trimesh.transform_points(np.asarray(m.vertices), poses[n]) for n, (m, _) in raw.items()
                              if m is not None])
        scale = float(target_extent_m) / float(np.ptp(pts, axis=0).max())
    if not (scale > 0.0 and np.isfinite(scale)):
        raise ValueError(f"scale must be positive, got {scale}")
    joints = [_scaled(j, scale) for j in joints]
    if inter.type == "prismatic":
        closed *= scale
    joints = _initial_values(joints, inter.name, closed)

    order = [root] + [name for name in links if name != root]
    art_links = []
    for name in order:
        mesh, _ = raw[name]
        if mesh is None:
            art_links.append(ArticulatedLink(name, None, [], geometry="none", convex_method="none"))
            continue
        scaled = plain_mesh(np.asarray(mesh.vertices) * scale, mesh.faces)
        fixed, label = _repair_link(urdf, name, scaled, remesh_pitch, max_faces, min_thickness_m=0.002)
        art_links.append(ArticulatedLink(name, fixed, [], geometry=label))

    inter_scaled = next(j for j in joints if j.name == inter.name)
    obj = ArticulatedObject(
        family="partnet", seed=int(seed), links=art_links, joints=joints,
        params={"scale": float(scale), "geometry_source": {n: src for n, (_, src) in raw.items()},
                "joint_name_arg": joint_name},
        interactable_joint=inter.name, closed=closed, opening_sign=sign,
        open_target=opening_target(inter.type, closed, sign, inter_scaled.lower, inter_scaled.upper),
        handle_pos_obj_m=np.zeros(3), handle_source="heuristic", source=str(folder),
    )
    _recentre(obj)
    try:
        obj.handle_pos_obj_m = _handle_heuristic(obj)
    except ValueError as e:
        raise ValueError(f"{urdf}: {e}") from e
    record = decompose_all(obj, decompose, coacd_params, seed)
    return write_object(obj, out_dir, density_kg_m3, record)


def _recentre(obj: ArticulatedObject) -> None:
    """Move the root frame so the bounding box is centred on x = y = 0 with its bottom at z = 0."""
    lo, hi = bbox_obj(obj)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    root = obj.links[0]
    if root.mesh is not None:
        root.mesh = translated_mesh(root.mesh, shift)
    for i, j in enumerate(obj.joints):
        if j.parent == root.name:
            obj.joints[i] = replace(j, origin_parent=translation_matrix(shift) @ j.origin_parent)
