"""Articulated objects: procedural families (nothing downloaded) and a PartNet-Mobility ingest.

Both write the same folder layout (see ``docs/articulated.md``)::

    <out_dir>/
        mobility.urdf            collision-only URDF: per link <inertial> + one <collision> per convex part
        articulation.json        the metadata (interactable joint, range, closed/open values, handle)
        meshes/<link>.obj        the link's closed surface, in the link frame (metres)
        meshes/<link>/convex_NNN.obj   the link's convex collision parts, in the link frame

Frames: ``_obj`` is the object frame, which is the root link's frame: z up, z = 0 is the bottom of
the object at the closed configuration, the bounding box is centred on x = y = 0, and the
procedural families open towards +x (their front). ``_link`` is a link's URDF frame. The root link
is static: load it with ``fix_root_link=True`` (:func:`dexdata.physics.sapien.articulated.load_articulated` does).

Procedural families (each randomised from one seed: sizes, hinge side / variant, handle style):
``laptop``, ``lid_box``, ``drawer``, ``door_cabinet`` (side door or oven door), ``faucet`` (lift or
swing lever). Every link surface is closed and outward-wound *by construction*: boxes, cylinders
and open boxes (a box with a cavity open on one side, one genus-0 surface). Parts of one link that
join (a handle on a door) overlap by ``_EMBED_M`` so no two shells share a vertex; the convex
collision parts are the exact convex pieces (boxes, cylinders), so no decomposition is needed.

Public API:
    ARTICULATED_FAMILIES, URDF_FILE, ARTICULATION_JSON, SCHEMA_VERSION
    ArticulatedLink, ArticulatedJoint, ArticulatedObject, CoacdParams
    generate_articulated(family, rng_or_seed) -> ArticulatedObject
    articulated_specs(count, families, seed) -> list[dict]
    write_articulated(spec, seed, out_dir, *, density_kg_m3) -> dict
    ingest_partnet(folder, out_dir, *, joint_name, scale, target_extent_m, decompose, ...) -> dict
    convex_decompose(mesh, params, seed) -> (list[trimesh.Trimesh], method)
    decompose_links(folder, params, seed) -> dict
    read_articulation(folder) -> dict
    validate_articulation(meta) -> list[str]

A SAPIEN scene loads a folder with :func:`dexdata.physics.sapien.articulated.load_articulated`.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from dexdata.config import from_config
from dexdata.errors import AssetError
from dexdata.io import atomic_dir, read_json, write_json
from dexdata.seeding import derive_seed

__all__ = [
    "ARTICULATED_FAMILIES",
    "URDF_FILE",
    "ARTICULATION_JSON",
    "SCHEMA_VERSION",
    "ArticulatedLink",
    "ArticulatedJoint",
    "ArticulatedObject",
    "CoacdParams",
    "generate_articulated",
    "articulated_specs",
    "write_articulated",
    "ingest_partnet",
    "convex_decompose",
    "decompose_links",
    "read_articulation",
    "validate_articulation",
]

URDF_FILE = "mobility.urdf"
ARTICULATION_JSON = "articulation.json"
MESH_DIR = "meshes"
SCHEMA_VERSION = 1

MOVABLE_TYPES = ("revolute", "prismatic")
JOINT_TYPES = ("revolute", "prismatic", "continuous", "fixed")

# parts of one link that join overlap by this much, so no two closed shells share a vertex
_EMBED_M = 0.001
# clearance between the moving part and the root at the closed configuration
_GAP_M = 0.001
# margin between a door/drawer front and the carcass outline
_MARGIN_M = 0.002
_KNOB_MAX_RADIUS_M = 0.018
# revolute opening target: this far from the closed value
OPEN_DELTA_RAD = 0.5
# prismatic opening target: this far from the closed value, or 80% of the travel if shorter
OPEN_DELTA_M = 0.1
# passive joint damping: a freely moving part loses its speed with this time constant
DAMPING_TIME_S = 0.2
# PhysX articulation joint friction coefficient (unitless) written for every movable joint
JOINT_FRICTION_COEF = 0.01
# a link without geometry (PartNet's empty "base") gets this tiny inertial so PhysX accepts it
_EMPTY_MASS_KG = 1e-3
_EMPTY_INERTIA_KG_M2 = 1e-8
_MIN_INERTIA_KG_M2 = 1e-10


# --------------------------------------------------------------------------------------------
# in-memory description
# --------------------------------------------------------------------------------------------


@dataclass
class ArticulatedLink:
    """One link: its closed surface and its convex collision parts, both in the link frame (m).

    ``geometry`` says how ``mesh`` was made: ``procedural``, ``watertight`` (ingested, already a
    closed volume), ``repaired`` (cleaned / holes filled), ``remeshed`` (voxel remesh),
    ``convex_hull`` (repair failed, the hull is used) or ``none`` (the link has no geometry).
    ``convex_method`` says how ``convex_parts`` were made: ``exact``, ``coacd`` or ``convex_hull``.
    """

    name: str
    mesh: trimesh.Trimesh | None
    convex_parts: list[trimesh.Trimesh]
    geometry: str = "procedural"
    convex_method: str = "exact"


@dataclass
class ArticulatedJoint:
    """One URDF joint. ``origin_parent`` (4, 4) is the joint (= child link) frame in the parent
    link frame at joint value 0; ``axis_joint`` (3,) is the unit axis in the joint frame; ``lower``
    and ``upper`` are in rad (revolute) or m (prismatic), None for continuous and fixed joints;
    ``initial`` is the value the object is built and loaded at."""

    name: str
    type: str
    parent: str
    child: str
    origin_parent: np.ndarray
    axis_joint: np.ndarray
    lower: float | None = None
    upper: float | None = None
    initial: float = 0.0


@dataclass
class ArticulatedObject:
    """A whole articulated object; the root link (static) is ``links[0]``.

    The interactable joint is ``interactable_joint``; it is closed at ``closed`` (its
    ``initial``), opens in the direction ``opening_sign`` (+1 or -1) and ``open_target`` is the
    opening goal. ``handle_pos_obj_m`` (3,) is a graspable point in the object frame at the
    initial configuration; ``handle_source`` is ``procedural`` (the generated handle) or
    ``heuristic`` (estimated from the moving part's geometry).
    """

    family: str
    seed: int | None
    params: dict[str, Any]
    links: list[ArticulatedLink]
    joints: list[ArticulatedJoint]
    interactable_joint: str
    closed: float
    opening_sign: int
    open_target: float
    handle_pos_obj_m: np.ndarray
    handle_source: str = "procedural"
    source: str | None = None

    @property
    def root_link(self) -> str:
        return self.links[0].name

    def joint(self, name: str) -> ArticulatedJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"no joint named {name!r}; joints: {[j.name for j in self.joints]}")


@dataclass(frozen=True)
class CoacdParams:
    """CoACD settings for per-link decomposition (small defaults: links are simple)."""

    threshold: float = 0.08
    max_convex_hull: int = 8
    preprocess_resolution: int = 30
    resolution: int = 1000
    mcts_iterations: int = 40
    mcts_nodes: int = 10
    mcts_max_depth: int = 2

    @classmethod
    def from_config(cls, cfg: dict) -> "CoacdParams":
        return from_config(cls, cfg)


# --------------------------------------------------------------------------------------------
# closed solids by construction
# --------------------------------------------------------------------------------------------


@dataclass
class _Solid:
    """A closed, outward-wound surface and the convex pieces that make up the same solid (obj frame)."""

    mesh: trimesh.Trimesh
    parts: list[trimesh.Trimesh]


def _plain(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(
        vertices=np.ascontiguousarray(vertices, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int64),
        process=False,
    )


def _concat(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Stack meshes into one (shells stay separate: no vertex is merged)."""
    verts, faces, offset = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces) + offset)
        offset += len(m.vertices)
    return _plain(np.concatenate(verts), np.concatenate(faces))


def _translated(mesh: trimesh.Trimesh, offset_m: np.ndarray) -> trimesh.Trimesh:
    return _plain(np.asarray(mesh.vertices) + np.asarray(offset_m, np.float64), mesh.faces)


def _box_mesh(lo_m, hi_m) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo_m, np.float64), np.asarray(hi_m, np.float64)
    if np.any(hi - lo <= 0.0):
        raise ValueError(f"box with non-positive size: lo={lo.tolist()}, hi={hi.tolist()}")
    box = trimesh.creation.box(extents=hi - lo)
    return _plain(np.asarray(box.vertices) + 0.5 * (lo + hi), box.faces)


def _box(lo_m, hi_m) -> _Solid:
    mesh = _box_mesh(lo_m, hi_m)
    return _Solid(mesh, [mesh])


def _box_around(centre_m, half_m) -> _Solid:
    c, h = np.asarray(centre_m, np.float64), np.asarray(half_m, np.float64)
    return _box(c - h, c + h)


def _cylinder(p0_m, p1_m, radius_m: float, sections: int = 24) -> _Solid:
    mesh = trimesh.creation.cylinder(
        radius=float(radius_m), segment=np.array([p0_m, p1_m], np.float64), sections=sections
    )
    mesh = _plain(mesh.vertices, mesh.faces)
    return _Solid(mesh, [mesh])


def _quads_to_tris(quads: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
    q = np.asarray(quads, dtype=np.int64)
    return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=0)


# quads of the canonical open box (cavity open towards +w), each wound outward (CCW from outside)
_OPEN_BOX_QUADS = [
    (0, 3, 2, 1),  # outer floor (-w)
    (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7),  # outer walls
    (4, 5, 9, 8), (5, 6, 10, 9), (6, 7, 11, 10), (7, 4, 8, 11),  # rim (+w)
    (12, 8, 9, 13), (13, 9, 10, 14), (14, 10, 11, 15), (15, 11, 8, 12),  # cavity walls
    (12, 13, 14, 15),  # cavity floor (+w)
]


def _open_box(lo_m, hi_m, cavity_lo_m, cavity_hi_m, open_axis: int) -> _Solid:
    """A box [lo, hi] with the cavity [cavity_lo, cavity_hi] open on the +``open_axis`` face.

    One closed genus-0 surface (16 vertices, 28 triangles). The cavity must lie strictly inside
    the box except on the open face, where ``cavity_hi[open_axis] == hi[open_axis]``. The convex
    parts are the floor slab and the four walls (a partition of the solid).
    """
    k = int(open_axis)
    perm = [(k + 1) % 3, (k + 2) % 3, k]  # canonical (u, v, w) -> axis index (a cyclic permutation)
    lo, hi, clo, chi = (np.asarray(a, np.float64)[perm] for a in (lo_m, hi_m, cavity_lo_m, cavity_hi_m))
    if not (np.all(lo < clo) and np.all(chi[:2] < hi[:2]) and np.all(clo < chi) and chi[2] == hi[2]):
        raise ValueError(
            f"open box: cavity {np.asarray(cavity_lo_m).tolist()}..{np.asarray(cavity_hi_m).tolist()} must lie "
            f"inside {np.asarray(lo_m).tolist()}..{np.asarray(hi_m).tolist()} and reach its +axis-{k} face"
        )
    (U0, V0, W0), (U1, V1, W1) = lo, hi
    (u0, v0, w0), (u1, v1) = clo, chi[:2]
    canonical = np.array([
        [U0, V0, W0], [U1, V0, W0], [U1, V1, W0], [U0, V1, W0],
        [U0, V0, W1], [U1, V0, W1], [U1, V1, W1], [U0, V1, W1],
        [u0, v0, W1], [u1, v0, W1], [u1, v1, W1], [u0, v1, W1],
        [u0, v0, w0], [u1, v0, w0], [u1, v1, w0], [u0, v1, w0],
    ])

    def to_axes(points: np.ndarray) -> np.ndarray:
        out = np.empty_like(points)
        out[:, perm] = points
        return out

    mesh = _plain(to_axes(canonical), _quads_to_tris(_OPEN_BOX_QUADS))
    slabs = [
        ([U0, V0, W0], [U1, V1, w0]),  # floor
        ([U0, V0, w0], [U1, v0, W1]), ([U0, v1, w0], [U1, V1, W1]),  # walls across u
        ([U0, v0, w0], [u0, v1, W1]), ([u1, v0, w0], [U1, v1, W1]),  # walls between them
    ]
    parts = []
    for a, b in slabs:
        corners = to_axes(np.array([[a[0], a[1], a[2]], [b[0], b[1], b[2]]]))
        parts.append(_box_mesh(corners.min(axis=0), corners.max(axis=0)))
    return _Solid(mesh, parts)


# --------------------------------------------------------------------------------------------
# handles
# --------------------------------------------------------------------------------------------


def _unit_axis(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    if np.count_nonzero(v) != 1 or abs(np.abs(v).sum() - 1.0) > 1e-12:
        raise ValueError(f"handle directions must be coordinate axes, got {v.tolist()}")
    return v


def _bar_handle(rng: np.random.Generator, face_centre_m, normal, along, max_len_m: float):
    """A pull bar on two standoffs on a panel face (outward ``normal``, bar along ``along``)."""
    n, a = _unit_axis(normal), _unit_axis(along)
    side = np.abs(np.cross(n, a))
    c = np.asarray(face_centre_m, np.float64)
    length = min(rng.uniform(0.06, 0.14), max_len_m)
    thick = rng.uniform(0.008, 0.014)
    clearance = rng.uniform(0.018, 0.03)  # room for the fingers between panel and bar
    round_bar = bool(rng.uniform() < 0.5)
    centre = c + n * (clearance + 0.5 * thick)
    ends = [centre - a * 0.5 * length, centre + a * 0.5 * length]
    feet = [c + s * a * (0.5 * length - 0.5 * thick) for s in (-1.0, 1.0)]
    if round_bar:
        solids = [_cylinder(ends[0], ends[1], 0.5 * thick)]
        solids += [_cylinder(f - n * _EMBED_M, f + n * (clearance + 0.5 * thick), 0.4 * thick) for f in feet]
    else:
        solids = [_box_around(centre, np.abs(a) * 0.5 * length + (np.abs(n) + side) * 0.5 * thick)]
        foot_half = side * 0.4 * thick + np.abs(a) * 0.4 * thick
        solids += [
            _box(np.minimum(f - n * _EMBED_M, f + n * (clearance + 0.5 * thick)) - foot_half,
                 np.maximum(f - n * _EMBED_M, f + n * (clearance + 0.5 * thick)) + foot_half)
            for f in feet
        ]
    params = {"handle_style": "bar_round" if round_bar else "bar_square", "handle_length_m": length,
              "handle_thickness_m": thick, "handle_clearance_m": clearance}
    return solids, centre, params


def _knob_handle(rng: np.random.Generator, face_centre_m, normal):
    n, c = _unit_axis(normal), np.asarray(face_centre_m, np.float64)
    radius = rng.uniform(0.010, _KNOB_MAX_RADIUS_M)
    length = rng.uniform(0.018, 0.03)
    solids = [_cylinder(c - n * _EMBED_M, c + n * length, radius)]
    params = {"handle_style": "knob", "handle_radius_m": radius, "handle_length_m": length}
    return solids, c + n * 0.6 * length, params


def _front_tab(rng: np.random.Generator, front_x_m: float, z_lo_m: float, z_hi_m: float,
               out_range_m: tuple[float, float], width_range_m: tuple[float, float], max_width_m: float):
    """A flat tab sticking out of a lid's front edge (+x)."""
    out = rng.uniform(*out_range_m)
    width = min(rng.uniform(*width_range_m), max_width_m)
    solid = _box((front_x_m - _EMBED_M, -0.5 * width, z_lo_m), (front_x_m + out, 0.5 * width, z_hi_m))
    grasp = np.array([front_x_m + 0.5 * out, 0.0, 0.5 * (z_lo_m + z_hi_m)])
    return [solid], grasp, {"handle_style": "tab", "handle_length_m": out, "handle_width_m": width}


# --------------------------------------------------------------------------------------------
# families
# --------------------------------------------------------------------------------------------


@dataclass
class _Design:
    """A family's output, everything in the object frame before centring."""

    root_name: str
    root: list[_Solid]
    child_name: str
    child: list[_Solid]
    joint_name: str
    joint_type: str
    hinge_obj_m: np.ndarray
    axis_obj: np.ndarray
    lower: float
    upper: float
    opening_sign: int
    handle_obj_m: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


def _laptop(rng: np.random.Generator) -> _Design:
    width = rng.uniform(0.22, 0.36)  # y
    depth = width * rng.uniform(0.62, 0.75)  # x
    base_t = rng.uniform(0.012, 0.022)
    lid_t = rng.uniform(0.005, 0.010)
    upper = rng.uniform(1.8, 2.2)
    z0 = base_t + _GAP_M
    base = [_box((-depth / 2, -width / 2, 0.0), (depth / 2, width / 2, base_t))]
    lid = [_box((-depth / 2, -width / 2, z0), (depth / 2, width / 2, z0 + lid_t))]
    params = {"width_m": width, "depth_m": depth, "base_thickness_m": base_t, "lid_thickness_m": lid_t}
    if rng.uniform() < 0.5:
        tab, handle, hp = _front_tab(rng, depth / 2, z0 + 0.2 * lid_t, z0 + 0.8 * lid_t,
                                     (0.003, 0.008), (0.03, 0.08), 0.5 * width)
        lid += tab
    else:
        handle, hp = np.array([depth / 2, 0.0, z0 + 0.5 * lid_t]), {"handle_style": "edge"}
    params.update(hp)
    return _Design("base", base, "lid", lid, "lid_hinge", "revolute",
                   np.array([-depth / 2, 0.0, z0]), np.array([0.0, -1.0, 0.0]), 0.0, upper, 1, handle, params)


def _lid_box(rng: np.random.Generator) -> _Design:
    length = rng.uniform(0.10, 0.30)  # x
    width = rng.uniform(0.08, 0.25)  # y
    height = rng.uniform(0.05, 0.16)  # body, z
    wall = rng.uniform(0.004, 0.010)
    floor = rng.uniform(0.004, 0.010)
    lid_t = rng.uniform(0.006, 0.014)
    overhang = rng.uniform(0.0, 0.006)
    upper = rng.uniform(1.6, 2.0)
    body = [_open_box((-length / 2, -width / 2, 0.0), (length / 2, width / 2, height),
                      (-length / 2 + wall, -width / 2 + wall, floor), (length / 2 - wall, width / 2 - wall, height), 2)]
    z0 = height + _GAP_M
    front = length / 2 + overhang
    lid = [_box((-front, -width / 2 - overhang, z0), (front, width / 2 + overhang, z0 + lid_t))]
    params = {"length_m": length, "width_m": width, "body_height_m": height, "wall_m": wall, "floor_m": floor,
              "lid_thickness_m": lid_t, "lid_overhang_m": overhang}
    if rng.uniform() < 0.5:
        handle_solids, handle, hp = _front_tab(rng, front, z0 + 0.2 * lid_t, z0 + 0.8 * lid_t,
                                               (0.01, 0.02), (0.02, 0.05), 0.6 * width)
    else:
        inset = _KNOB_MAX_RADIUS_M + rng.uniform(0.005, 0.015)  # the knob stays on the lid
        handle_solids, handle, hp = _knob_handle(rng, (front - inset, 0.0, z0 + lid_t), (0.0, 0.0, 1.0))
        hp["handle_inset_m"] = inset
    params.update(hp)
    return _Design("body", body, "lid", lid + handle_solids, "lid_hinge", "revolute",
                   np.array([-front, 0.0, z0]), np.array([0.0, -1.0, 0.0]), 0.0, upper, 1, handle, params)


def _carcass(rng: np.random.Generator, height_range_m: tuple[float, float]) -> tuple[dict[str, float], float]:
    dims = {
        "depth_m": rng.uniform(0.15, 0.32),  # x (the front and handle stick out up to 6 cm)
        "width_m": rng.uniform(0.15, 0.40),  # y
        "height_m": rng.uniform(*height_range_m),  # z
        "wall_m": rng.uniform(0.008, 0.015),
        "front_thickness_m": rng.uniform(0.010, 0.018),
    }
    return dims, dims["depth_m"] / 2 + _GAP_M


def _drawer(rng: np.random.Generator) -> _Design:
    p, x_front = _carcass(rng, (0.08, 0.25))
    d, w, h, t, tf = p["depth_m"], p["width_m"], p["height_m"], p["wall_m"], p["front_thickness_m"]
    clr = 0.002
    carcass = [_open_box((-d / 2, -w / 2, 0.0), (d / 2, w / 2, h),
                         (-d / 2 + t, -w / 2 + t, t), (d / 2, w / 2 - t, h - t), 0)]
    panel = _box((x_front, -w / 2 + _MARGIN_M, _MARGIN_M), (x_front + tf, w / 2 - _MARGIN_M, h - _MARGIN_M))
    x0, x1 = -d / 2 + t + clr, x_front + _EMBED_M
    half_w = w / 2 - t - clr
    z0 = t + clr
    tray_h = (h - 2 * t - 2 * clr) * rng.uniform(0.6, 0.9)
    tray_t = rng.uniform(0.004, 0.008)
    tray = _open_box((x0, -half_w, z0), (x1, half_w, z0 + tray_h),
                     (x0 + tray_t, -half_w + tray_t, z0 + tray_t), (x1 - tray_t, half_w - tray_t, z0 + tray_h), 2)
    face = (x_front + tf, 0.0, h / 2)
    if rng.uniform() < 0.6:
        handle_solids, handle, hp = _bar_handle(rng, face, (1, 0, 0), (0, 1, 0), w - 2 * _MARGIN_M - 0.02)
    else:
        handle_solids, handle, hp = _knob_handle(rng, face, (1, 0, 0))
    travel = (x1 - x0) * rng.uniform(0.7, 0.85)
    p.update(hp, tray_height_m=tray_h, tray_wall_m=tray_t, travel_m=travel)
    return _Design("carcass", carcass, "drawer", [panel, tray] + handle_solids, "drawer_slide", "prismatic",
                   np.array([x_front, 0.0, h / 2]), np.array([1.0, 0.0, 0.0]), 0.0, travel, 1, handle, p)


def _door_cabinet(rng: np.random.Generator) -> _Design:
    p, x_front = _carcass(rng, (0.15, 0.40))
    d, w, h, t, tf = p["depth_m"], p["width_m"], p["height_m"], p["wall_m"], p["front_thickness_m"]
    oven = bool(rng.uniform() < 0.3)
    bar = bool(rng.uniform() < 0.6)
    if oven:
        # hinge on the door's front bottom edge: its centre of mass is behind the hinge, so gravity
        # holds it closed, and no part of it dips below the hinge while it opens
        plinth = rng.uniform(0.005, 0.02)
        carcass = [_open_box((-d / 2, -w / 2, 0.0), (d / 2, w / 2, h),
                             (-d / 2 + t, -w / 2 + t, plinth + t), (d / 2, w / 2 - t, h - t), 0)]
        door = [_box((x_front, -w / 2 + _MARGIN_M, plinth), (x_front + tf, w / 2 - _MARGIN_M, h - _MARGIN_M))]
        inset = rng.uniform(0.025, 0.045)
        face = (x_front + tf, 0.0, h - _MARGIN_M - inset)
        hinge, axis, sign = np.array([x_front + tf, 0.0, plinth]), np.array([0.0, 1.0, 0.0]), 1
        lower, upper = 0.0, rng.uniform(1.2, 1.5)
        along, max_len = (0, 1, 0), w - 2 * _MARGIN_M - 0.02
        p.update(variant="oven", plinth_m=plinth, handle_inset_m=inset)
    else:
        carcass = [_open_box((-d / 2, -w / 2, 0.0), (d / 2, w / 2, h),
                             (-d / 2 + t, -w / 2 + t, t), (d / 2, w / 2 - t, h - t), 0)]
        door = [_box((x_front, -w / 2 + _MARGIN_M, _MARGIN_M), (x_front + tf, w / 2 - _MARGIN_M, h - _MARGIN_M))]
        hinge_side = 1 if rng.uniform() < 0.5 else -1  # +1: hinge on the +y edge
        inset = rng.uniform(0.025, 0.045)
        z_handle = h * rng.uniform(0.4, 0.6)
        face = (x_front + tf, -hinge_side * (w / 2 - _MARGIN_M - inset), z_handle)
        hinge = np.array([x_front, hinge_side * (w / 2 - _MARGIN_M), h / 2])
        axis = np.array([0.0, 0.0, 1.0])
        # about +z, the free edge (on the -hinge_side) swings to +x for a hinge_side-signed angle
        sign = hinge_side
        reach = rng.uniform(1.5, 2.0)
        lower, upper = (0.0, reach) if sign > 0 else (-reach, 0.0)
        along, max_len = (0, 0, 1), 0.6 * (h - 2 * _MARGIN_M)
        p.update(variant="side", hinge_side=hinge_side, handle_inset_m=inset)
    if bar:
        handle_solids, handle, hp = _bar_handle(rng, face, (1, 0, 0), along, max_len)
    else:
        handle_solids, handle, hp = _knob_handle(rng, face, (1, 0, 0))
    p.update(hp)
    return _Design("carcass", carcass, "door", door + handle_solids, "door_hinge", "revolute",
                   hinge, axis, lower, upper, sign, handle, p)


def _faucet(rng: np.random.Generator) -> _Design:
    base_r = rng.uniform(0.03, 0.05)
    base_t = rng.uniform(0.008, 0.015)
    body_r = rng.uniform(0.014, 0.022)
    body_h = rng.uniform(0.08, 0.16)  # top of the body
    spout_z = body_h * rng.uniform(0.55, 0.75)
    spout_s = rng.uniform(0.012, 0.02)
    spout_len = rng.uniform(0.08, 0.14)
    tip = rng.uniform(0.015, 0.03)
    root = [
        _cylinder((0, 0, 0), (0, 0, base_t), base_r, sections=32),
        _cylinder((0, 0, base_t - _EMBED_M), (0, 0, body_h), body_r),
        _box((0.0, -spout_s / 2, spout_z - spout_s / 2), (spout_len, spout_s / 2, spout_z + spout_s / 2)),
        _box((spout_len - spout_s, -spout_s / 2, spout_z - spout_s / 2 - tip),
             (spout_len - 0.5 * _EMBED_M, spout_s / 2, spout_z - spout_s / 2 + _EMBED_M)),
    ]
    arm_len = rng.uniform(0.06, 0.11)
    arm_w = rng.uniform(0.010, 0.018)
    arm_h = rng.uniform(0.006, 0.010)
    p = {"base_radius_m": base_r, "base_thickness_m": base_t, "body_radius_m": body_r, "body_height_m": body_h,
         "spout_height_m": spout_z, "spout_section_m": spout_s, "spout_length_m": spout_len,
         "lever_length_m": arm_len, "lever_width_m": arm_w, "lever_thickness_m": arm_h, "handle_style": "lever"}
    if rng.uniform() < 0.5:  # lift: the lever tilts up about a horizontal axis
        hub_r = rng.uniform(0.008, 0.012)
        zp = body_h + _GAP_M + hub_r
        lever = [_cylinder((0, -0.8 * body_r, zp), (0, 0.8 * body_r, zp), hub_r),
                 _box((0.0, -arm_w / 2, zp - arm_h / 2), (arm_len, arm_w / 2, zp + arm_h / 2))]
        hinge, axis, sign = np.array([0.0, 0.0, zp]), np.array([0.0, -1.0, 0.0]), 1
        lower, upper = 0.0, rng.uniform(0.7, 1.0)
        z_arm = zp
        p.update(variant="lift", hub_radius_m=hub_r)
    else:  # swing: the lever turns about the vertical body axis
        hub_r = body_r * rng.uniform(0.7, 0.95)
        hub_h = rng.uniform(0.015, 0.03)
        z_bottom, z_top = body_h + _GAP_M, body_h + _GAP_M + hub_h
        lever = [_cylinder((0, 0, z_bottom), (0, 0, z_top), hub_r),
                 _box((0.0, -arm_w / 2, z_top - arm_h), (arm_len, arm_w / 2, z_top + 0.002))]
        hinge, axis = np.array([0.0, 0.0, z_bottom]), np.array([0.0, 0.0, 1.0])
        sign = 1 if rng.uniform() < 0.5 else -1
        reach = rng.uniform(0.8, 1.2)
        lower, upper = -reach, reach
        z_arm = z_top + 0.002 - arm_h / 2
        p.update(variant="swing", hub_radius_m=hub_r, hub_height_m=hub_h)
    handle = np.array([0.75 * arm_len, 0.0, z_arm])
    return _Design("base", root, "lever", lever, "lever_joint", "revolute", hinge, axis, lower, upper, sign, handle, p)


_BUILDERS: dict[str, Callable[[np.random.Generator], _Design]] = {
    "laptop": _laptop,
    "lid_box": _lid_box,
    "drawer": _drawer,
    "door_cabinet": _door_cabinet,
    "faucet": _faucet,
}

ARTICULATED_FAMILIES: tuple[str, ...] = tuple(_BUILDERS)


def _check_family(family: str) -> None:
    if family not in _BUILDERS:
        raise ValueError(
            f"unknown articulated family {family!r}; valid families: {', '.join(ARTICULATED_FAMILIES)}"
        )


def _open_target(joint_type: str, closed: float, sign: int, lower: float, upper: float) -> float:
    """Closed + sign * 0.5 rad (revolute) or + sign * min(0.1 m, 80% of the travel) (prismatic),
    clipped into the joint range."""
    room = (upper - closed) if sign > 0 else (closed - lower)
    delta = OPEN_DELTA_RAD if joint_type == "revolute" else min(OPEN_DELTA_M, 0.8 * room)
    return float(np.clip(closed + sign * min(delta, room), lower, upper))


def _translation(p_m) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p_m
    return t


def _assemble(family: str, seed: int | None, design: _Design) -> ArticulatedObject:
    """Centre the design (bounding box on x = y = 0, bottom at z = 0) and build the links."""
    verts = np.concatenate([s.mesh.vertices for s in design.root + design.child])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    hinge = design.hinge_obj_m + shift
    to_child = shift - hinge  # object frame -> child link frame (the joint frame, axes unrotated)
    root = ArticulatedLink(
        design.root_name,
        _translated(_concat([s.mesh for s in design.root]), shift),
        [_translated(p, shift) for s in design.root for p in s.parts],
    )
    child = ArticulatedLink(
        design.child_name,
        _translated(_concat([s.mesh for s in design.child]), to_child),
        [_translated(p, to_child) for s in design.child for p in s.parts],
    )
    joint = ArticulatedJoint(design.joint_name, design.joint_type, root.name, child.name, _translation(hinge),
                             design.axis_obj.astype(np.float64), float(design.lower), float(design.upper), 0.0)
    params = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in design.params.items()}
    return ArticulatedObject(
        family=family, seed=seed, params=params, links=[root, child], joints=[joint],
        interactable_joint=joint.name, closed=0.0, opening_sign=int(design.opening_sign),
        open_target=_open_target(joint.type, 0.0, design.opening_sign, joint.lower, joint.upper),
        handle_pos_obj_m=design.handle_obj_m + shift, handle_source="procedural",
    )


def generate_articulated(family: str, rng_or_seed: np.random.Generator | int) -> ArticulatedObject:
    """One random articulated object of ``family`` (closed configuration, object frame centred).

    Args:
        family: one of :data:`ARTICULATED_FAMILIES`.
        rng_or_seed: an int seed (recorded in the object) or a ``numpy.random.Generator`` (the
            object's ``seed`` is then None); the only source of randomness.

    Raises:
        ValueError: unknown family.
    """
    _check_family(family)
    if isinstance(rng_or_seed, np.random.Generator):
        rng, seed = rng_or_seed, None
    else:
        seed = int(rng_or_seed)
        rng = np.random.default_rng(seed)
    return _assemble(family, seed, _BUILDERS[family](rng))


def articulated_specs(count: int, families: Sequence[str] | None, seed: int) -> list[dict]:
    """Deterministic list of ``count`` specs cycling through ``families`` (default all).

    Each spec is ``{"object_id": "art-<family>-<index:04d>", "family": str, "seed": int}`` with
    ``seed = derive_seed(seed, "articulated", index)``.
    """
    if count < 0:
        raise ValueError(f"articulated count must be >= 0, got {count}")
    fams = list(ARTICULATED_FAMILIES if families is None else families)
    if not fams:
        raise ValueError("articulated families list is empty; valid: " + ", ".join(ARTICULATED_FAMILIES))
    for fam in fams:
        _check_family(fam)
    return [
        {"object_id": f"art-{fams[i % len(fams)]}-{i:04d}", "family": fams[i % len(fams)],
         "seed": derive_seed(seed, "articulated", i)}
        for i in range(count)
    ]


# --------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------


def _joint_motion(joint: ArticulatedJoint, q: float) -> np.ndarray:
    """(4, 4) motion of the child in the joint frame at joint value ``q`` (rad or m)."""
    t = np.eye(4)
    if joint.type in ("revolute", "continuous"):
        t[:3, :3] = Rotation.from_rotvec(joint.axis_joint * q).as_matrix()
    elif joint.type == "prismatic":
        t[:3, 3] = joint.axis_joint * q
    return t


def _link_poses(root: str, joints: Sequence[ArticulatedJoint]) -> dict[str, np.ndarray]:
    """(4, 4) pose of every link (reachable from ``root``) in the root frame, joints at ``initial``."""
    children: dict[str, list[ArticulatedJoint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    poses = {root: np.eye(4)}
    stack = [root]
    while stack:
        parent = stack.pop()
        for j in children.get(parent, []):
            poses[j.child] = poses[parent] @ j.origin_parent @ _joint_motion(j, j.initial)
            stack.append(j.child)
    return poses


def _transform(mesh: trimesh.Trimesh, t: np.ndarray) -> trimesh.Trimesh:
    return _plain(trimesh.transform_points(np.asarray(mesh.vertices), t), mesh.faces)


def _bbox_obj(obj: ArticulatedObject) -> np.ndarray:
    """(2, 3) bounding box of every link surface in the object frame at the initial configuration."""
    poses = _link_poses(obj.root_link, obj.joints)
    pts = np.concatenate([trimesh.transform_points(np.asarray(l.mesh.vertices), poses[l.name])
                          for l in obj.links if l.mesh is not None])
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    return f"{float(x) + 0.0:.9g}"  # + 0.0 turns -0.0 into 0.0


def _fs(values) -> str:
    return " ".join(_f(v) for v in np.asarray(values, np.float64).ravel())


def _write_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    lines = [f"v {_f(x)} {_f(y)} {_f(z)}" for x, y, z in np.asarray(mesh.vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces)]
    path.write_text("# dexdata articulated\n" + "\n".join(lines) + "\n")


def _file_stems(names: Sequence[str]) -> dict[str, str]:
    """A file-safe, unique stem per link name."""
    stems: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "link"
        base, i = stem, 1
        while stem.lower() in used:
            stem, i = f"{base}_{i}", i + 1
        used.add(stem.lower())
        stems[name] = stem
    return stems


def _inertial(mesh: trimesh.Trimesh | None, density_kg_m3: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, centre of mass (3,) m in the link frame, inertia (3, 3) kg m^2 about it, link axes)."""
    from dexdata.assets.repair import mass_properties

    if mesh is None:
        return _EMPTY_MASS_KG, np.zeros(3), np.eye(3) * _EMPTY_INERTIA_KG_M2
    props = mass_properties(mesh, 1.0, density_kg_m3)
    moments, axes = np.linalg.eigh(0.5 * (props["inertia"] + props["inertia"].T))
    inertia = axes @ np.diag(np.maximum(moments, _MIN_INERTIA_KG_M2)) @ axes.T
    return float(props["mass_kg"]), np.asarray(props["center_of_mass"], np.float64), 0.5 * (inertia + inertia.T)


def _passive_damping(joint: ArticulatedJoint, mass_kg: float, com_m: np.ndarray, inertia: np.ndarray) -> float:
    """Damping that stops the child's free motion with time constant ``DAMPING_TIME_S``:
    N m s/rad (about the axis, through the joint origin) or N s/m."""
    if joint.type == "prismatic":
        return mass_kg / DAMPING_TIME_S
    a = joint.axis_joint
    r = com_m - a * float(a @ com_m)  # centre of mass off the axis
    i_axis = float(a @ inertia @ a) + mass_kg * float(r @ r)
    return i_axis / DAMPING_TIME_S


def _check_object(obj: ArticulatedObject) -> None:
    names = [l.name for l in obj.links]
    errors = []
    if len(set(names)) != len(names):
        errors.append(f"link names are not unique: {names}")
    for j in obj.joints:
        if j.type not in JOINT_TYPES:
            errors.append(f"joint {j.name!r}: type {j.type!r} not in {JOINT_TYPES}")
        if j.parent not in names or j.child not in names:
            errors.append(f"joint {j.name!r} connects unknown links {j.parent!r} -> {j.child!r}")
    joint = next((j for j in obj.joints if j.name == obj.interactable_joint), None)
    if joint is None:
        errors.append(f"interactable joint {obj.interactable_joint!r} is not a joint")
    elif joint.type not in MOVABLE_TYPES or joint.lower is None or not joint.lower < joint.upper:
        errors.append(f"interactable joint {joint.name!r} must be revolute/prismatic with lower < upper")
    elif not (joint.lower <= obj.closed <= joint.upper and joint.lower <= obj.open_target <= joint.upper):
        errors.append(f"closed {obj.closed} / open target {obj.open_target} outside [{joint.lower}, {joint.upper}]")
    if obj.opening_sign not in (-1, 1):
        errors.append(f"opening_sign must be +1 or -1, got {obj.opening_sign}")
    if errors:
        raise ValueError(f"articulated object {obj.family!r}: " + "; ".join(errors))


def _xml_origin(parent: ET.Element, t: np.ndarray) -> None:
    rpy = Rotation.from_matrix(t[:3, :3]).as_euler("xyz") if not np.allclose(t[:3, :3], np.eye(3)) else np.zeros(3)
    ET.SubElement(parent, "origin", xyz=_fs(t[:3, 3]), rpy=_fs(rpy))


def _urdf_text(obj: ArticulatedObject, part_files: dict[str, list[str]], inertials: dict[str, tuple],
               damping: dict[str, float]) -> str:
    robot = ET.Element("robot", name=f"{obj.family}_{obj.seed}" if obj.seed is not None else obj.family)
    for link in obj.links:
        el = ET.SubElement(robot, "link", name=link.name)
        mass, com, inertia = inertials[link.name]
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fs(com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(mass))
        ET.SubElement(inertial, "inertia", ixx=_f(inertia[0, 0]), ixy=_f(inertia[0, 1]), ixz=_f(inertia[0, 2]),
                      iyy=_f(inertia[1, 1]), iyz=_f(inertia[1, 2]), izz=_f(inertia[2, 2]))
        for i, rel in enumerate(part_files[link.name]):
            col = ET.SubElement(el, "collision", name=f"{link.name}_convex_{i:03d}")
            ET.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(ET.SubElement(col, "geometry"), "mesh", filename=rel)
    for j in obj.joints:
        el = ET.SubElement(robot, "joint", name=j.name, type=j.type)
        _xml_origin(el, j.origin_parent)
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        if j.type != "fixed":
            ET.SubElement(el, "axis", xyz=_fs(j.axis_joint))
            if j.type in MOVABLE_TYPES:
                ET.SubElement(el, "limit", lower=_f(j.lower), upper=_f(j.upper), effort="100", velocity="10")
            ET.SubElement(el, "dynamics", damping=_f(damping[j.name]), friction=_f(JOINT_FRICTION_COEF))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _vec(values) -> list[float]:
    """A JSON list of floats, with rounding noise below 1e-12 set to 0."""
    v = np.asarray(values, np.float64)
    return np.where(np.abs(v) < 1e-12, 0.0, v).tolist()


def _pull_dir_obj(joint_type: str, axis_obj: np.ndarray, origin_obj: np.ndarray, handle_obj: np.ndarray,
                  sign: int) -> list[float] | None:
    """Unit direction (object frame) the handle point moves in when the joint starts to open."""
    if joint_type == "prismatic":
        v = sign * axis_obj
    else:
        v = sign * np.cross(axis_obj, handle_obj - origin_obj)
    n = float(np.linalg.norm(v))
    return _vec(v / n) if n > 1e-9 else None


def _metadata(obj: ArticulatedObject, stems: dict[str, str], part_files: dict[str, list[str]],
              inertials: dict[str, tuple], damping: dict[str, float], density_kg_m3: float,
              decomposition: dict[str, Any]) -> dict[str, Any]:
    poses = _link_poses(obj.root_link, obj.joints)
    joints_meta = []
    for j in obj.joints:
        frame = poses[j.parent] @ j.origin_parent
        entry = {
            "name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
            "axis_obj": _vec(frame[:3, :3] @ j.axis_joint), "origin_obj_m": _vec(frame[:3, 3]),
            "lower": j.lower, "upper": j.upper, "initial": float(j.initial),
        }
        if j.type != "fixed":
            entry.update(damping=damping[j.name], friction_coef=JOINT_FRICTION_COEF)
        joints_meta.append(entry)
    inter = obj.joint(obj.interactable_joint)
    frame = poses[inter.parent] @ inter.origin_parent
    axis_obj, origin_obj = frame[:3, :3] @ inter.axis_joint, frame[:3, 3]
    handle = np.asarray(obj.handle_pos_obj_m, np.float64)
    links_meta = []
    for link in obj.links:
        mass, com, _ = inertials[link.name]
        links_meta.append({
            "name": link.name,
            "mesh": f"{MESH_DIR}/{stems[link.name]}.obj" if link.mesh is not None else None,
            "convex_parts": part_files[link.name],
            "geometry": link.geometry, "convex_method": link.convex_method,
            "mass_kg": mass, "com_link_m": _vec(com),
        })
    return {
        "schema_version": SCHEMA_VERSION,
        "family": obj.family,
        "seed": obj.seed,
        "source": obj.source,
        "params": obj.params,
        "urdf": URDF_FILE,
        "root_link": obj.root_link,
        "links": links_meta,
        "joints": joints_meta,
        "interactable": {
            "link": inter.child,
            "joint": inter.name,
            "type": inter.type,
            "unit": "rad" if inter.type == "revolute" else "m",
            "axis_obj": _vec(axis_obj),
            "origin_obj_m": _vec(origin_obj),
            "lower": float(inter.lower),
            "upper": float(inter.upper),
            "closed": float(obj.closed),
            "open_target": float(obj.open_target),
            "opening_sign": int(obj.opening_sign),
            "handle_pos_obj_m": _vec(handle),
            "handle_pull_dir_obj": _pull_dir_obj(inter.type, axis_obj, origin_obj, handle, obj.opening_sign),
            "handle_source": obj.handle_source,
            "damping": damping[inter.name],
            "friction_coef": JOINT_FRICTION_COEF,
        },
        "bbox_obj_m": _vec(_bbox_obj(obj)),
        "density_kg_m3": float(density_kg_m3),
        "decomposition": decomposition,
    }


def _write_object(obj: ArticulatedObject, out_dir: str | Path, density_kg_m3: float,
                  decomposition: dict[str, Any]) -> dict[str, Any]:
    """Write the folder (URDF, meshes, articulation.json) atomically; return the metadata."""
    _check_object(obj)
    if not (density_kg_m3 > 0.0 and np.isfinite(density_kg_m3)):
        raise ValueError(f"density_kg_m3 must be positive, got {density_kg_m3}")
    stems = _file_stems([l.name for l in obj.links])
    inertials = {l.name: _inertial(l.mesh, density_kg_m3) for l in obj.links}
    damping = {}
    for j in obj.joints:
        if j.type != "fixed":
            damping[j.name] = _passive_damping(j, *inertials[j.child])
    part_files = {l.name: [f"{MESH_DIR}/{stems[l.name]}/convex_{i:03d}.obj" for i in range(len(l.convex_parts))]
                  for l in obj.links}
    meta = _metadata(obj, stems, part_files, inertials, damping, density_kg_m3, decomposition)
    with atomic_dir(out_dir) as tmp:
        (tmp / MESH_DIR).mkdir()
        for link in obj.links:
            if link.mesh is not None:
                _write_obj(link.mesh, tmp / MESH_DIR / f"{stems[link.name]}.obj")
            if link.convex_parts:
                (tmp / MESH_DIR / stems[link.name]).mkdir()
            for part, rel in zip(link.convex_parts, part_files[link.name]):
                _write_obj(part, tmp / rel)
        (tmp / URDF_FILE).write_text(_urdf_text(obj, part_files, inertials, damping))
        write_json(tmp / ARTICULATION_JSON, meta)
    return meta


def write_articulated(spec: str | ArticulatedObject, seed: int | None, out_dir: str | Path, *,
                      density_kg_m3: float = 600.0) -> dict[str, Any]:
    """Generate (if ``spec`` is a family name) and write one articulated object folder.

    Args:
        spec: a family of :data:`ARTICULATED_FAMILIES` or an :class:`ArticulatedObject`.
        seed: the seed for a family name; for an object None or its own seed.
        out_dir: the folder to write (replaced whole, atomically).
        density_kg_m3: uniform density for link masses and inertias.

    Returns:
        The ``articulation.json`` content.
    """
    if isinstance(spec, ArticulatedObject):
        if seed is not None and spec.seed != seed:
            raise ValueError(f"seed {seed} given for an object generated with seed {spec.seed}")
        obj = spec
    elif isinstance(spec, str):
        if seed is None:
            raise ValueError(f"a seed is needed to generate family {spec!r}")
        obj = generate_articulated(spec, int(seed))
    else:
        raise TypeError(f"spec must be a family name or an ArticulatedObject, got {type(spec).__name__}")
    return _write_object(obj, out_dir, density_kg_m3, {"method": obj.links[0].convex_method})


# --------------------------------------------------------------------------------------------
# URDF parsing (PartNet-Mobility input and our own output)
# --------------------------------------------------------------------------------------------


@dataclass
class _Geom:
    kind: str  # mesh | box | cylinder | sphere
    origin: np.ndarray  # (4, 4) in the link frame
    filename: str = ""
    path: Path | None = None
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0
    length: float = 0.0


@dataclass
class _UrdfLink:
    name: str
    collisions: list[_Geom]
    visuals: list[_Geom]


def _floats(urdf: Path, text: str | None, n: int, what: str, default: Sequence[float] | None) -> np.ndarray:
    if text is None:
        if default is None:
            raise ValueError(f"{urdf}: {what}: missing")
        return np.asarray(default, np.float64)
    try:
        values = [float(v) for v in text.split()]
    except ValueError as e:
        raise ValueError(f"{urdf}: {what}: not numbers: {text!r}") from e
    if len(values) != n or not np.all(np.isfinite(values)):
        raise ValueError(f"{urdf}: {what}: expected {n} finite numbers, got {text!r}")
    return np.asarray(values, np.float64)


def _origin(urdf: Path, el: ET.Element, what: str) -> np.ndarray:
    o = el.find("origin")
    t = np.eye(4)
    if o is None:
        return t
    t[:3, 3] = _floats(urdf, o.get("xyz"), 3, f"{what} origin xyz", (0, 0, 0))
    t[:3, :3] = Rotation.from_euler("xyz", _floats(urdf, o.get("rpy"), 3, f"{what} origin rpy", (0, 0, 0))).as_matrix()
    return t


def _resolve_mesh(urdf: Path, filename: str) -> Path:
    name = filename[len("package://"):] if filename.startswith("package://") else filename
    if name.startswith("file://"):
        name = name[len("file://"):]
    path = Path(name)
    return path if path.is_absolute() else urdf.parent / path


def _parse_geom(urdf: Path, el: ET.Element, what: str) -> _Geom | None:
    geom = el.find("geometry")
    if geom is None or len(geom) == 0:
        raise ValueError(f"{urdf}: {what} has no <geometry> shape")
    shape = geom[0]
    origin = _origin(urdf, el, what)
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise ValueError(f"{urdf}: {what}: <mesh> without a filename")
        return _Geom("mesh", origin, filename=filename, path=_resolve_mesh(urdf, filename),
                     scale=_floats(urdf, shape.get("scale"), 3, f"{what} mesh scale", (1, 1, 1)))
    if shape.tag == "box":
        return _Geom("box", origin, size=_floats(urdf, shape.get("size"), 3, f"{what} box size", None))
    if shape.tag == "cylinder":
        return _Geom("cylinder", origin, radius=float(_floats(urdf, shape.get("radius"), 1, f"{what} radius", None)[0]),
                     length=float(_floats(urdf, shape.get("length"), 1, f"{what} length", None)[0]))
    if shape.tag == "sphere":
        return _Geom("sphere", origin, radius=float(_floats(urdf, shape.get("radius"), 1, f"{what} radius", None)[0]))
    raise ValueError(f"{urdf}: {what}: unsupported geometry <{shape.tag}>")


def _parse_joint(urdf: Path, el: ET.Element, link_names: set[str]) -> ArticulatedJoint:
    name = el.get("name")
    jtype = el.get("type")
    what = f"joint {name!r}"
    if not name:
        raise ValueError(f"{urdf}: a <joint> has no name")
    if jtype not in JOINT_TYPES:
        raise ValueError(f"{urdf}: {what}: type {jtype!r} not supported (supported: {', '.join(JOINT_TYPES)})")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ValueError(f"{urdf}: {what}: needs <parent link=...> and <child link=...>")
    for ref in (parent.get("link"), child.get("link")):
        if ref not in link_names:
            raise ValueError(f"{urdf}: {what} refers to link {ref!r}, which is not defined")
    axis_el = el.find("axis")
    axis = _floats(urdf, None if axis_el is None else axis_el.get("xyz"), 3, f"{what} axis", (1, 0, 0))
    norm = float(np.linalg.norm(axis))
    if jtype != "fixed" and norm < 1e-9:
        raise ValueError(f"{urdf}: {what}: axis is zero")
    axis = axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0])
    lower = upper = None
    if jtype in MOVABLE_TYPES:
        limit = el.find("limit")
        lim = {} if limit is None else limit.attrib
        lower = float(_floats(urdf, lim.get("lower"), 1, f"{what} limit lower", (0.0,))[0])
        upper = float(_floats(urdf, lim.get("upper"), 1, f"{what} limit upper", (0.0,))[0])
    return ArticulatedJoint(name, jtype, parent.get("link"), child.get("link"), _origin(urdf, el, what), axis,
                            lower, upper)


def _parse_urdf(urdf: Path) -> tuple[list[_UrdfLink], list[ArticulatedJoint], str]:
    """Links, joints and the root link name of a URDF; ValueError naming the file on any problem."""
    try:
        root_el = ET.parse(urdf).getroot()
    except ET.ParseError as e:
        raise ValueError(f"{urdf}: malformed XML: {e}") from e
    if root_el.tag != "robot":
        raise ValueError(f"{urdf}: top element is <{root_el.tag}>, expected <robot>")
    links: list[_UrdfLink] = []
    for el in root_el.findall("link"):
        name = el.get("name")
        if not name:
            raise ValueError(f"{urdf}: a <link> has no name")
        if any(l.name == name for l in links):
            raise ValueError(f"{urdf}: link {name!r} is defined twice")
        cols = [_parse_geom(urdf, c, f"link {name!r} collision {i}") for i, c in enumerate(el.findall("collision"))]
        vis = [_parse_geom(urdf, v, f"link {name!r} visual {i}") for i, v in enumerate(el.findall("visual"))]
        links.append(_UrdfLink(name, cols, vis))
    if not links:
        raise ValueError(f"{urdf}: no <link> elements")
    names = {l.name for l in links}
    joints = [_parse_joint(urdf, el, names) for el in root_el.findall("joint")]
    if len({j.name for j in joints}) != len(joints):
        raise ValueError(f"{urdf}: joint names are not unique")
    children = [j.child for j in joints]
    twice = sorted({c for c in children if children.count(c) > 1})
    if twice:
        raise ValueError(f"{urdf}: links {twice} have more than one parent joint")
    roots = [l.name for l in links if l.name not in set(children)]
    if len(roots) != 1:
        raise ValueError(f"{urdf}: expected one root link (a link that is no joint's child), found {roots}")
    reached = set(_link_poses(roots[0], joints))
    if reached != names:
        raise ValueError(f"{urdf}: links {sorted(names - reached)} are not connected to the root {roots[0]!r}")
    return links, joints, roots[0]


# --------------------------------------------------------------------------------------------
# ingest
# --------------------------------------------------------------------------------------------


def _geom_mesh(urdf: Path, link: str, g: _Geom) -> trimesh.Trimesh:
    """One geometry element as a mesh in the link frame (input units)."""
    from dexdata.assets.repair import load_mesh

    if g.kind == "mesh":
        if g.path is None or not g.path.is_file():
            raise FileNotFoundError(
                f"{urdf}: link {link!r} references mesh file {g.filename!r}, which does not exist ({g.path})"
            )
        try:
            mesh = load_mesh(g.path)
        except AssetError as e:
            raise ValueError(f"{urdf}: link {link!r}: mesh {g.filename!r}: {e.reason}") from e
        mesh = _plain(np.asarray(mesh.vertices) * g.scale, mesh.faces)
    elif g.kind == "box":
        mesh = _box_mesh(-0.5 * g.size, 0.5 * g.size)
    elif g.kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=g.radius, height=g.length, sections=24)
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=g.radius)
    return _transform(mesh, g.origin)


def _link_raw_mesh(urdf: Path, link: _UrdfLink) -> tuple[trimesh.Trimesh | None, str]:
    """All collision (else visual) geometry of a link merged into one mesh, and which was used."""
    geoms, source = (link.collisions, "collision") if link.collisions else (link.visuals, "visual")
    if not geoms:
        return None, "none"
    return _concat([_geom_mesh(urdf, link.name, g) for g in geoms]), source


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


def _hull(vertices: np.ndarray, min_thickness_m: float) -> trimesh.Trimesh:
    """The convex hull of points; flat point sets are thickened to ``min_thickness_m`` first."""
    pts = np.asarray(vertices, np.float64)
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    thin = vt[-1]
    extent = np.ptp(centred @ thin)
    if extent < min_thickness_m:
        pts = np.concatenate([pts + thin * 0.5 * min_thickness_m, pts - thin * 0.5 * min_thickness_m])
    hull = trimesh.convex.convex_hull(pts)
    return _plain(hull.vertices, hull.faces)


def _repair_link(urdf: Path, name: str, mesh: trimesh.Trimesh, remesh_pitch: float, max_faces: int,
                 min_thickness_m: float) -> tuple[trimesh.Trimesh, str]:
    """A closed volume for one link: repaired, remeshed, or (when that fails) the convex hull."""
    from dexdata.assets.repair import decimate_mesh, repair_mesh

    try:
        fixed, report = repair_mesh(mesh, path=urdf, remesh_pitch=remesh_pitch)
    except AssetError:
        return _hull(mesh.vertices, min_thickness_m), "convex_hull"
    if report["remeshed"]:
        fixed, _ = decimate_mesh(fixed, max_faces)
        label = "remeshed"
    elif report["was_watertight"] and not report["filled_holes"] and report["removed_faces"] == 0:
        label = "watertight"
    else:
        label = "repaired"
    return _plain(fixed.vertices, fixed.faces), label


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
    poses = _link_poses(obj.root_link, obj.joints)
    links = {l.name: l for l in obj.links}
    parts = [_transform(links[n].mesh, poses[n]) for n in _descendants(obj.joints, joint.child)
             if links[n].mesh is not None]
    if not parts:
        raise ValueError(f"moving part of joint {joint.name!r} has no geometry, no handle can be placed")
    moving = _concat(parts)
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


def convex_decompose(mesh: trimesh.Trimesh, params: CoacdParams = CoacdParams(),
                     seed: int = 0) -> tuple[list[trimesh.Trimesh], str]:
    """CoACD convex parts of one link mesh (same frame), or its convex hull if CoACD fails.

    Returns:
        (parts, method) with method ``coacd`` or ``convex_hull``.
    """
    import coacd

    coacd.set_log_level("error")
    try:
        result = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32)),
            threshold=float(params.threshold), max_convex_hull=int(params.max_convex_hull),
            preprocess_resolution=int(params.preprocess_resolution), resolution=int(params.resolution),
            mcts_iterations=int(params.mcts_iterations), mcts_nodes=int(params.mcts_nodes),
            mcts_max_depth=int(params.mcts_max_depth), seed=int(seed) % (2**31 - 1),
        )
    except Exception:  # noqa: BLE001 - CoACD raises plain RuntimeErrors
        result = []
    parts = []
    for verts, faces in result:
        if len(verts) >= 4:
            hull = trimesh.convex.convex_hull(np.asarray(verts, np.float64))
            if hull.volume > 0.0:
                parts.append(_plain(hull.vertices, hull.faces))
    if not parts:
        return [_hull(mesh.vertices, 1e-4)], "convex_hull"
    return parts, "coacd"


def _decompose_all(obj: ArticulatedObject, decompose: str, params: CoacdParams, seed: int) -> dict[str, Any]:
    """Fill every link's convex parts in place; return the decomposition record."""
    for link in obj.links:
        if link.mesh is None:
            link.convex_parts, link.convex_method = [], "none"
        elif decompose == "coacd":
            link.convex_parts, link.convex_method = convex_decompose(
                link.mesh, params, derive_seed(seed, "articulated-coacd", link.name))
        else:
            link.convex_parts, link.convex_method = [_hull(link.mesh.vertices, 1e-4)], "convex_hull"
    record: dict[str, Any] = {"method": decompose}
    if decompose == "coacd":
        record.update(asdict(params), seed=int(seed))
    return record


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
        remesh_pitch, max_faces: repair settings (see :func:`dexdata.assets.repair.repair_mesh`).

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
    links, joints, root = _parse_urdf(urdf)
    inter = _choose_joint(urdf, joints, joint_name)
    closed, sign = _closed_and_sign(inter.lower, inter.upper)
    raw = {l.name: _link_raw_mesh(urdf, l) for l in links}
    if all(m is None for m, _ in raw.values()):
        raise ValueError(f"{urdf}: no link has any geometry")

    joints = _initial_values(joints, inter.name, closed)
    if target_extent_m is not None:
        if not target_extent_m > 0.0:
            raise ValueError(f"target_extent_m must be positive, got {target_extent_m}")
        poses = _link_poses(root, joints)
        pts = np.concatenate([trimesh.transform_points(np.asarray(m.vertices), poses[n]) for n, (m, _) in raw.items()
                              if m is not None])
        scale = float(target_extent_m) / float(np.ptp(pts, axis=0).max())
    if not (scale > 0.0 and np.isfinite(scale)):
        raise ValueError(f"scale must be positive, got {scale}")
    joints = [_scaled(j, scale) for j in joints]
    if inter.type == "prismatic":
        closed *= scale
    joints = _initial_values(joints, inter.name, closed)

    order = [root] + [l.name for l in links if l.name != root]
    art_links = []
    for name in order:
        mesh, _ = raw[name]
        if mesh is None:
            art_links.append(ArticulatedLink(name, None, [], geometry="none", convex_method="none"))
            continue
        scaled = _plain(np.asarray(mesh.vertices) * scale, mesh.faces)
        fixed, label = _repair_link(urdf, name, scaled, remesh_pitch, max_faces, min_thickness_m=0.002)
        art_links.append(ArticulatedLink(name, fixed, [], geometry=label))

    inter_scaled = next(j for j in joints if j.name == inter.name)
    obj = ArticulatedObject(
        family="partnet", seed=int(seed), links=art_links, joints=joints,
        params={"scale": float(scale), "geometry_source": {n: src for n, (_, src) in raw.items()},
                "joint_name_arg": joint_name},
        interactable_joint=inter.name, closed=closed, opening_sign=sign,
        open_target=_open_target(inter.type, closed, sign, inter_scaled.lower, inter_scaled.upper),
        handle_pos_obj_m=np.zeros(3), handle_source="heuristic", source=str(folder),
    )
    _recentre(obj)
    try:
        obj.handle_pos_obj_m = _handle_heuristic(obj)
    except ValueError as e:
        raise ValueError(f"{urdf}: {e}") from e
    record = _decompose_all(obj, decompose, coacd_params, seed)
    return _write_object(obj, out_dir, density_kg_m3, record)


def _recentre(obj: ArticulatedObject) -> None:
    """Move the root frame so the bounding box is centred on x = y = 0 with its bottom at z = 0."""
    lo, hi = _bbox_obj(obj)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    root = obj.links[0]
    if root.mesh is not None:
        root.mesh = _translated(root.mesh, shift)
    for i, j in enumerate(obj.joints):
        if j.parent == root.name:
            obj.joints[i] = replace(j, origin_parent=_translation(shift) @ j.origin_parent)


# --------------------------------------------------------------------------------------------
# reading, validation, re-decomposition
# --------------------------------------------------------------------------------------------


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


def _read_object(folder: Path) -> tuple[ArticulatedObject, dict[str, Any]]:
    """The in-memory object of a written folder (link meshes, kinematics, metadata)."""
    meta = read_articulation(folder)
    _, joints, _ = _parse_urdf(folder / meta["urdf"])
    initial = {j["name"]: j["initial"] for j in meta["joints"]}
    joints = [replace(j, initial=float(initial[j.name])) for j in joints]
    links = []
    for l in meta["links"]:
        mesh = None
        if l["mesh"]:
            loaded = trimesh.load(folder / l["mesh"], force="mesh", process=False)
            mesh = _plain(loaded.vertices, loaded.faces)
        parts = [trimesh.load(folder / p, force="mesh", process=False) for p in l["convex_parts"]]
        links.append(ArticulatedLink(l["name"], mesh, [_plain(p.vertices, p.faces) for p in parts],
                                     geometry=l["geometry"], convex_method=l["convex_method"]))
    inter = meta["interactable"]
    obj = ArticulatedObject(
        family=meta["family"], seed=meta["seed"], params=meta["params"], links=links, joints=joints,
        interactable_joint=inter["joint"], closed=float(inter["closed"]), opening_sign=int(inter["opening_sign"]),
        open_target=float(inter["open_target"]), handle_pos_obj_m=np.asarray(inter["handle_pos_obj_m"], np.float64),
        handle_source=inter["handle_source"], source=meta.get("source"),
    )
    return obj, meta


def decompose_links(folder: str | Path, params: CoacdParams = CoacdParams(), seed: int = 0) -> dict[str, Any]:
    """Re-decompose every link of a written folder with CoACD (in place, atomically).

    Each link's closed surface ``meshes/<link>.obj`` is split into convex parts
    (``meshes/<link>/convex_NNN.obj``; a link whose CoACD run fails gets its convex hull), the
    URDF collisions and ``articulation.json`` are rewritten to list them. Per-link seeds derive
    from ``seed`` and the link name.

    Returns:
        The new ``articulation.json`` content.
    """
    folder = Path(folder)
    obj, meta = _read_object(folder)
    record = _decompose_all(obj, "coacd", params, seed)
    return _write_object(obj, folder, float(meta["density_kg_m3"]), record)
