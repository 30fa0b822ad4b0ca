"""Load, repair, remesh and normalise object meshes (the DexGraspNet-style asset step).

Pipeline per object: :func:`load_mesh` -> :func:`repair_mesh` -> :func:`normalise_mesh` ->
(later, once the object scale is chosen) :func:`mass_properties`.

Repair policy (what :func:`repair_mesh` does, in order):

1. merge duplicate vertices (by position only), drop degenerate faces (zero area / repeated
   index) and duplicate faces (same vertex set, either winding), drop unreferenced vertices;
2. fix winding consistency, outward normals and inversion (``trimesh.repair``), fill small holes
   (trimesh fills 3- and 4-edge holes);
3. if the mesh is now a valid volume (watertight, consistent winding, volume > 0) it is returned;
4. otherwise it is remeshed watertight, like DexGraspNet's ManifoldPlus step: the surface is
   voxelised at ``remesh_pitch`` (relative to the farthest-vertex radius about the bounding-box
   centre, i.e. in units of the normalised object); the shell is dilated by
   ``close_iterations`` voxels (which seals holes up to about ``2 * close_iterations + 1``
   voxels across), the space it encloses is filled (flood fill from outside), the solid is
   eroded back by the same amount, and marching cubes extracts the boundary of the solid.

Rejection criterion for open surfaces: the voxel fill must *enclose* voxels, i.e. voxels that are
in the filled solid but not in what the dilate/erode morphology of the shell produces by itself
(so fillets and bridged slots do not count); there must be at least ``min_interior_ratio``
times as many as there are shell voxels. An open surface (plane, lone triangle, half-sphere
shell, a box with a hole wider than about ``2 * close_iterations + 1`` voxels) lets the outside
flood in and encloses nothing; it is rejected with ``AssetError(path, "repair", "open mesh could
not be made watertight ...")`` instead of being turned into a thin slab. Consequence: whether a
hole is "small" is judged at the remesh pitch, and a non-watertight object whose walls are
thinner than about two voxels can be rejected too. Flat meshes (all vertices coplanar) are
rejected before voxelising. Self-intersections are not checked (they are tolerated).

Accuracy of the remesh: the surface lies about 0.3-0.5 voxel outside the true one (a few
percent of volume at pitch 0.02) and has many faces (~10^4-10^5 at pitch 0.02; no decimation).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy import ndimage

from dexdata.errors import AssetError
from dexdata.objects import geometry
from dexdata.objects.geometry import surface_points

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "load_mesh",
    "repair_mesh",
    "normalise_mesh",
    "mass_properties",
]

SUPPORTED_EXTENSIONS: tuple[str, ...] = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")

# a mesh is flat if its thinnest principal extent is below this fraction of its largest
_FLAT_RATIO = 1e-6
# the voxel grid may not exceed this many cells (protects against absurd pitches)
_MAX_VOXELS = 400**3


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------


def _scan_text_nonfinite(path: Path, suffix: str) -> bool:
    """True if a text OBJ/OFF file has a vertex line with nan/inf (trimesh may drop it)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8 * 1024 * 1024)
    except OSError:
        return False
    text = head.decode("latin-1").lower()
    if "nan" not in text and "inf" not in text:
        return False
    for line in text.splitlines():
        tokens = line.split()
        if not tokens:
            continue
        if suffix == ".obj" and tokens[0] != "v":
            continue
        for tok in tokens[1:4] if suffix == ".obj" else tokens:
            try:
                if not np.isfinite(float(tok)):
                    return True
            except ValueError:
                continue
    return False


def load_mesh(path: str | Path, *, merge_vertices: bool = True) -> trimesh.Trimesh:
    """Load one mesh file as a single triangle mesh.

    Supported: .obj .stl .ply .glb .gltf .off. A scene (e.g. glTF with several nodes) is
    flattened: each geometry is moved by its scene-graph transform and all are concatenated.
    Visuals (uv, colours, normals) are dropped. With ``merge_vertices`` (default) vertices at the
    same position are merged (STL stores a triangle soup; OBJ/glTF split vertices at uv seams);
    nothing else is changed: faces are kept as in the file (degenerate ones too), see
    :func:`repair_mesh` for the cleaning.

    Raises:
        AssetError(path, "load", reason): missing file, empty file, unsupported extension,
            unparseable / not a mesh, no faces, NaN or infinite vertex coordinates.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if not p.exists():
        raise AssetError(p, "load", "file does not exist")
    if not p.is_file():
        raise AssetError(p, "load", "not a regular file")
    if suffix not in SUPPORTED_EXTENSIONS:
        raise AssetError(
            p,
            "load",
            f"unsupported extension {suffix or '(none)'!r}; supported: {', '.join(SUPPORTED_EXTENSIONS)}",
        )
    if p.stat().st_size == 0:
        raise AssetError(p, "load", "file is empty (0 bytes)")
    if suffix in (".obj", ".off") and _scan_text_nonfinite(p, suffix):
        raise AssetError(p, "load", "vertex coordinates contain NaN or infinite values")
    try:
        loaded = trimesh.load(str(p), file_type=suffix[1:], process=False, force=None)
    except Exception as exc:  # trimesh raises many types for bad files
        raise AssetError(p, "load", f"could not parse {suffix} file: {type(exc).__name__}: {exc}") from exc

    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry.get(geom_name)
            if isinstance(geom, trimesh.Trimesh) and len(geom.faces) > 0:
                g = geom.copy()
                g.apply_transform(transform)
                parts.append(g)
        if not parts:
            kinds = sorted({type(g).__name__ for g in loaded.geometry.values()})
            what = f" (contains only {', '.join(kinds)})" if kinds else ""
            raise AssetError(p, "load", f"not a mesh: no triangle geometry found{what}")
        mesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    elif isinstance(loaded, trimesh.Trimesh):
        mesh = loaded
    else:
        raise AssetError(
            p, "load", f"not a mesh: file holds a {type(loaded).__name__} without faces"
        )
    if len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise AssetError(p, "load", "mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise AssetError(p, "load", "vertex coordinates contain NaN or infinite values")
    # plain vertices + faces only: drop visuals so merging is by position
    out = trimesh.Trimesh(
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        faces=np.asarray(mesh.faces, dtype=np.int64),
        process=False,
    )
    if merge_vertices:
        out.merge_vertices(merge_tex=True, merge_norm=True)
    return out


# --------------------------------------------------------------------------------------------
# repair
# --------------------------------------------------------------------------------------------


def _is_valid_volume(mesh: trimesh.Trimesh) -> bool:
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0.0)


def _radius(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """(bounding-box centre (3,), farthest-vertex distance from it)."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    return centre, float(np.linalg.norm(vertices - centre, axis=1).max())


def _voxel_remesh(
    mesh: trimesh.Trimesh,
    *,
    path: str | Path | None,
    pitch_rel: float,
    close_iterations: int,
    min_interior_ratio: float,
) -> trimesh.Trimesh:
    from skimage.measure import marching_cubes

    _, radius = _radius(mesh.vertices)
    pitch = float(pitch_rel) * radius
    pad = 2 + close_iterations
    lo = mesh.vertices.min(axis=0) - pad * pitch
    hi = mesh.vertices.max(axis=0) + pad * pitch
    shape = np.ceil((hi - lo) / pitch).astype(np.int64) + 1
    if int(np.prod(shape)) > _MAX_VOXELS:
        raise AssetError(
            path,
            "repair",
            f"remesh grid {tuple(int(s) for s in shape)} too large for remesh_pitch={pitch_rel}",
        )
    points = surface_points(mesh.triangles, 0.5 * pitch)
    idx = np.floor((points - lo) / pitch + 0.5).astype(np.int64)
    idx = np.clip(idx, 0, shape - 1)
    shell = np.zeros(tuple(shape), dtype=bool)
    shell[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    if close_iterations > 0:
        # dilate the shell (seals holes up to ~2k+1 voxels), fill, erode the solid back by k
        thick = ndimage.binary_dilation(shell, iterations=close_iterations)
        k = close_iterations
        solid = ndimage.binary_erosion(ndimage.binary_fill_holes(thick), iterations=k, border_value=0)
        # what the morphology alone produces, without any enclosed space (fillets, slots)
        unfilled = ndimage.binary_erosion(thick, iterations=k, border_value=0)
        solid |= shell
        unfilled |= shell
    else:
        solid = ndimage.binary_fill_holes(shell)
        unfilled = shell
    # enclosed = voxels that exist only because the surface encloses them; an open surface lets
    # the outside flood in and encloses (almost) nothing
    n_interior = int(np.count_nonzero(solid & ~unfilled))
    n_shell = int(np.count_nonzero(shell))
    if n_interior == 0 or n_interior < min_interior_ratio * n_shell:
        raise AssetError(
            path,
            "repair",
            "open mesh could not be made watertight: the voxel fill at pitch "
            f"{pitch_rel:g} (relative) encloses {n_interior} interior voxels beyond a surface "
            f"shell of {n_shell} (need >= {min_interior_ratio:g} x shell; holes wider than about "
            f"{2 * close_iterations + 1} voxels are not sealed)",
        )
    # field: outside 0, shell 0.6, interior 1 -> the 0.5 level sits just outside shell centres
    field = np.where(shell & solid, 0.6, 0.0)
    field[solid & ~shell] = 1.0
    field = np.pad(field, 1)
    verts, faces, _, _ = marching_cubes(field, level=0.5, allow_degenerate=False)
    verts = (verts - 1.0) * pitch + lo
    out = trimesh.Trimesh(vertices=verts, faces=faces, process=True)
    out.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(out)
    trimesh.repair.fix_inversion(out, multibody=True)
    trimesh.repair.fix_normals(out, multibody=True)
    if not _is_valid_volume(out):
        raise AssetError(path, "repair", "voxel remesh did not produce a watertight volume")
    return out


def _remesh_reason(mesh: trimesh.Trimesh) -> str:
    """Why a cleaned mesh is not yet a valid volume (what the remesh is for)."""
    if not mesh.is_watertight:
        return f"not closed: {geometry.boundary_edge_count(mesh)} boundary edge(s) left after hole filling"
    if not mesh.is_winding_consistent:
        return "winding could not be made consistent"
    return f"non-positive volume ({mesh.volume:.3g}) after fixing the winding"


def repair_mesh(
    mesh: trimesh.Trimesh,
    *,
    path: str | Path | None = None,
    remesh_pitch: float,
    min_faces: int = 4,
    allow_remesh: bool = True,
    close_iterations: int = 1,
    min_interior_ratio: float = 0.01,
    allow_multiple_bodies: bool = True,
) -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """Repair a mesh into a watertight, outward-wound volume (see the module docstring).

    Args:
        mesh: input mesh (not modified).
        path: the source file, used in error messages.
        remesh_pitch: voxel size for the watertight remesh, relative to the farthest-vertex
            radius about the bounding-box centre (1 = the normalised object's radius),
            e.g. 0.02; also the resolution at which separate bodies are told apart.
        min_faces: fewer faces than this after cleaning is an error.
        allow_remesh: if False, a mesh that is still not a volume after cleaning is an error.
        close_iterations: dilation (voxels) used to seal small holes before the fill; it also
            bridges slots narrower than about ``2 * close_iterations`` voxels.
        min_interior_ratio: interior voxels / shell voxels below this rejects the mesh as open.
        allow_multiple_bodies: keep a mesh of several separate bodies (else it is rejected). The
            asset stage passes ``objects.repair.allow_multiple_bodies`` (default false); articulated
            links (several parts of one rigid link) keep the default, true.

    Returns:
        (repaired mesh, report) with report keys n_vertices_in, n_faces_in, merged_vertices,
        was_watertight (after merging vertices), degenerate_faces_collapsed, removed_faces (all faces
        dropped: degenerate, duplicate, non-manifold fins), nonmanifold_edges,
        nonmanifold_faces_dropped, faces_flipped, filled_holes, hole_faces_added, num_bodies,
        remeshed, remesh_reason ("" when not remeshed), n_vertices_out, n_faces_out, volume (in the
        mesh's units cubed).

    Raises:
        AssetError(path, "repair", reason): too few faces, flat mesh, several bodies, non-manifold
            edges that cannot be repaired locally, open surface, failure.
    """
    if remesh_pitch is None or not (0.0 < float(remesh_pitch) < 1.0):
        raise ValueError(f"remesh_pitch must be in (0, 1) (relative to radius 1), got {remesh_pitch}")
    report: dict[str, Any] = {
        "n_vertices_in": int(len(mesh.vertices)),
        "n_faces_in": int(len(mesh.faces)),
    }
    if len(mesh.faces) == 0:
        raise AssetError(path, "repair", "mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise AssetError(path, "repair", "vertex coordinates contain NaN or infinite values")
    work = trimesh.Trimesh(
        vertices=np.array(mesh.vertices, dtype=np.float64),
        faces=np.array(mesh.faces, dtype=np.int64),
        process=False,
    )
    n_v = len(work.vertices)
    work.merge_vertices(merge_tex=True, merge_norm=True)
    n_merged = n_v - len(work.vertices)
    # topology of the input once coincident vertices are one (a triangle soup of a closed
    # surface counts as watertight), before any face is removed or added
    report["was_watertight"] = bool(work.is_watertight)

    # zero-area faces are collapsed (the surface stays closed), not deleted
    n_f = len(work.faces)
    work, collapsed, merged = geometry.collapse_degenerate_faces(work, trimesh.tol.merge)
    report["degenerate_faces_collapsed"] = int(collapsed)
    work.update_faces(work.nondegenerate_faces())
    work.update_faces(work.unique_faces())
    work.remove_unreferenced_vertices()
    report["merged_vertices"] = int(n_merged + merged)
    if len(work.faces) < min_faces:
        raise AssetError(
            path,
            "repair",
            f"only {len(work.faces)} non-degenerate face(s) left, need at least {min_faces}",
        )

    # flat: thinnest principal extent ~ 0 -> no volume can exist
    centred = work.vertices - work.vertices.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[-1] <= _FLAT_RATIO * sv[0]:
        raise AssetError(path, "repair", "mesh is flat (all vertices coplanar): it has no volume")

    # non-manifold edges: fins dropped, touching closed parts unwelded; never thickened into a solid
    work, nm = geometry.repair_non_manifold(work)
    report["nonmanifold_edges"] = nm["nonmanifold_edges"]
    report["nonmanifold_faces_dropped"] = nm["nonmanifold_faces_dropped"]
    if nm["nonmanifold_edges_left"]:
        raise AssetError(
            path,
            "repair",
            f"non-manifold: {nm['nonmanifold_edges_left']} edge(s) shared by more than two faces and "
            "no closed part to keep (an open surface with fins or flaps, or open parts larger than "
            "the closed ones); not remeshed into a solid",
        )
    work.remove_unreferenced_vertices()
    report["removed_faces"] = int(n_f - len(work.faces))

    before = np.array(work.faces)
    trimesh.repair.fix_winding(work)
    trimesh.repair.fix_inversion(work, multibody=True)
    trimesh.repair.fix_normals(work, multibody=True)
    report["faces_flipped"] = geometry.face_flips(before, np.asarray(work.faces))
    filled = False
    n_f = len(work.faces)
    if not work.is_watertight:
        trimesh.repair.fill_holes(work)
        filled = len(work.faces) > n_f
        if filled:
            trimesh.repair.fix_winding(work)
            trimesh.repair.fix_normals(work, multibody=True)
    report["filled_holes"] = bool(filled)
    report["hole_faces_added"] = int(len(work.faces) - n_f)

    bodies = geometry.count_bodies(work, float(remesh_pitch) * _radius(work.vertices)[1])
    if bodies > 1 and not allow_multiple_bodies:
        raise AssetError(
            path,
            "repair",
            f"several bodies: the mesh holds {bodies} separate bodies (objects.repair."
            "allow_multiple_bodies is false: one object per file)",
        )
    report["num_bodies"] = int(bodies)

    remeshed, reason = False, ""
    if not _is_valid_volume(work):
        reason = _remesh_reason(work)
        if not allow_remesh:
            raise AssetError(
                path,
                "repair",
                f"mesh is not a closed volume after repair ({reason}) and remeshing is disabled",
            )
        work = _voxel_remesh(
            work,
            path=path,
            pitch_rel=float(remesh_pitch),
            close_iterations=int(close_iterations),
            min_interior_ratio=float(min_interior_ratio),
        )
        remeshed = True
    report["remeshed"] = remeshed
    report["remesh_reason"] = reason
    report["n_vertices_out"] = int(len(work.vertices))
    report["n_faces_out"] = int(len(work.faces))
    report["volume"] = float(work.volume)
    return work, report


# --------------------------------------------------------------------------------------------
# normalisation and mass properties
# --------------------------------------------------------------------------------------------


def normalise_mesh(
    mesh: trimesh.Trimesh,
    *,
    path: str | Path | None = None,
    unit_m: float = 1.0,
    min_extent_m: float | None = None,
    max_extent_m: float | None = None,
) -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """Centre on the bounding-box centre and scale so the farthest vertex is at distance 1.

    The bounding-box centre (not the centroid) is used: it depends only on the vertices, is
    defined for any mesh and matches DexGraspNet's centre-then-scale convention. The mapping is
    ``v_norm = (v + offset) * scale`` with ``offset = -centre`` and ``scale = 1 / radius``.

    Args:
        mesh: input mesh (not modified).
        path: source file for error messages.
        unit_m: metres per mesh unit, only used by the extent limits.
        min_extent_m / max_extent_m: optional sanity limits on the largest bounding-box side
            (in metres); None (default) means no rejection.

    Returns:
        (normalised mesh, info) with info keys ``offset`` (3,), ``scale`` (float),
        ``original_radius`` (mesh units), ``original_extent`` (3,) bounding-box sides (mesh units).

    Raises:
        AssetError(path, "normalise", reason): zero/non-finite radius or extent out of limits.
    """
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    if len(verts) == 0 or not np.isfinite(verts).all():
        raise AssetError(path, "normalise", "mesh has no finite vertices")
    centre, radius = _radius(verts)
    extent = verts.max(axis=0) - verts.min(axis=0)
    if not np.isfinite(radius) or radius <= 0.0:
        raise AssetError(path, "normalise", f"mesh has zero size (radius {radius})")
    size_m = float(extent.max()) * float(unit_m)
    if min_extent_m is not None and size_m < min_extent_m:
        raise AssetError(
            path, "normalise", f"object extent {size_m:.3g} m is below min_extent_m={min_extent_m}"
        )
    if max_extent_m is not None and size_m > max_extent_m:
        raise AssetError(
            path, "normalise", f"object extent {size_m:.3g} m is above max_extent_m={max_extent_m}"
        )
    offset = -centre
    scale = 1.0 / radius
    new_verts = (verts + offset) * scale
    # exact unit radius despite rounding
    new_verts /= np.linalg.norm(new_verts, axis=1).max()
    out = trimesh.Trimesh(vertices=new_verts, faces=np.array(mesh.faces), process=False)
    info = {
        "offset": offset,
        "scale": float(scale),
        "original_radius": float(radius),
        "original_extent": extent,
    }
    return out, info


def mass_properties(
    mesh_unit: trimesh.Trimesh,
    scale_m: float,
    density_kg_m3: float,
    *,
    path: str | Path | None = None,
) -> dict[str, Any]:
    """Mass properties of ``mesh_unit`` scaled by ``scale_m`` (metres per unit), uniform density.

    Volume scales with s^3, the inertia of unit density with s^5.

    Returns:
        dict with ``volume_m3`` (float), ``mass_kg`` (float), ``center_of_mass`` (3,) in metres
        in the scaled object frame, ``inertia`` (3, 3) kg m^2 about the centre of mass
        (object axes), ``principal_moments`` (3,) ascending and ``principal_axes`` (3, 3)
        (columns are the axes).

    Raises:
        ValueError: non-positive scale or density.
        AssetError(path, "mass", reason): the mesh is not a closed volume.
    """
    if not (scale_m > 0.0 and np.isfinite(scale_m)):
        raise ValueError(f"scale_m must be positive, got {scale_m}")
    if not (density_kg_m3 > 0.0 and np.isfinite(density_kg_m3)):
        raise ValueError(f"density_kg_m3 must be positive, got {density_kg_m3}")
    if not _is_valid_volume(mesh_unit):
        raise AssetError(path, "mass", "mesh is not a watertight volume with positive volume")
    props = trimesh.triangles.mass_properties(mesh_unit.triangles, density=1.0)
    s = float(scale_m)
    volume_m3 = float(props.volume) * s**3
    mass_kg = float(density_kg_m3) * volume_m3
    inertia = np.asarray(props.inertia, dtype=np.float64) * float(density_kg_m3) * s**5
    inertia = 0.5 * (inertia + inertia.T)
    moments, axes = np.linalg.eigh(inertia)
    return {
        "volume_m3": volume_m3,
        "mass_kg": mass_kg,
        "center_of_mass": np.asarray(props.center_mass, dtype=np.float64) * s,
        "inertia": inertia,
        "principal_moments": moments,
        "principal_axes": axes,
    }


def decimate_mesh(mesh: trimesh.Trimesh, max_faces: int, max_volume_change: float = 0.02) -> tuple[trimesh.Trimesh, bool]:
    """Quadric decimation down to ``max_faces`` (fast-simplification), keeping a valid volume.

    Voxel remeshing produces 10^4-10^5 faces; every later step (CoACD, BVH queries, files on disk)
    is cheaper with fewer. The decimated mesh is cleaned (merged vertices, no degenerate or
    duplicate faces) and accepted only if it is still watertight, consistently wound, and its
    volume changed by less than ``max_volume_change``; otherwise the input is returned.

    Returns:
        (mesh, decimated): the mesh to use and whether it was decimated.
    """
    if len(mesh.faces) <= max_faces:
        return mesh, False
    out = mesh.simplify_quadric_decimation(face_count=int(max_faces))
    out.merge_vertices()
    out.update_faces(out.nondegenerate_faces())
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    ok = (
        out.is_watertight and out.is_winding_consistent and out.volume > 0
        and abs(out.volume / mesh.volume - 1.0) < max_volume_change
    )
    return (out, True) if ok else (mesh, False)
