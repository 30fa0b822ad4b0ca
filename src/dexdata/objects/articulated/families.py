"""Procedural articulated families (nothing downloaded), each randomised from one seed:
``laptop``, ``lid_box``, ``drawer``, ``door_cabinet`` (side door or oven door), ``faucet`` (lift or
swing lever).

Every link surface is closed and outward-wound *by construction*: boxes, cylinders and open boxes (a
box with a cavity open on one side, one genus-0 surface). Parts of one link that join (a handle on a
door) overlap by ``_EMBED_M`` so no two shells share a vertex; the convex collision parts are the
exact convex pieces (boxes, cylinders), so no decomposition is needed. The families open towards +x
(their front).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from dexdata.objects.articulated.model import (
    ArticulatedJoint, ArticulatedLink, ArticulatedObject, box_mesh, concat_meshes, opening_target,
    plain_mesh, translated_mesh, translation_matrix,
)
from dexdata.seeding import derive_seed


# parts of one link that join overlap by this much, so no two closed shells share a vertex
_EMBED_M = 0.001


# clearance between the moving part and the root at the closed configuration
_GAP_M = 0.001


# margin between a door/drawer front and the carcass outline
_MARGIN_M = 0.002


_KNOB_MAX_RADIUS_M = 0.018


@dataclass
class _Solid:
    """A closed, outward-wound surface and the convex pieces that make up the same solid (obj frame)."""

    mesh: trimesh.Trimesh
    parts: list[trimesh.Trimesh]


def _box(lo_m, hi_m) -> _Solid:
    mesh = box_mesh(lo_m, hi_m)
    return _Solid(mesh, [mesh])


def _box_around(centre_m, half_m) -> _Solid:
    c, h = np.asarray(centre_m, np.float64), np.asarray(half_m, np.float64)
    return _box(c - h, c + h)


def _cylinder(p0_m, p1_m, radius_m: float, sections: int = 24) -> _Solid:
    mesh = trimesh.creation.cylinder(
        radius=float(radius_m), segment=np.array([p0_m, p1_m], np.float64), sections=sections
    )
    mesh = plain_mesh(mesh.vertices, mesh.faces)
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

    mesh = plain_mesh(to_axes(canonical), _quads_to_tris(_OPEN_BOX_QUADS))
    slabs = [
        ([U0, V0, W0], [U1, V1, w0]),  # floor
        ([U0, V0, w0], [U1, v0, W1]), ([U0, v1, w0], [U1, V1, W1]),  # walls across u
        ([U0, v0, w0], [u0, v1, W1]), ([u1, v0, w0], [U1, v1, W1]),  # walls between them
    ]
    parts = []
    for a, b in slabs:
        corners = to_axes(np.array([[a[0], a[1], a[2]], [b[0], b[1], b[2]]]))
        parts.append(box_mesh(corners.min(axis=0), corners.max(axis=0)))
    return _Solid(mesh, parts)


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


def _assemble(family: str, seed: int | None, design: _Design) -> ArticulatedObject:
    """Centre the design (bounding box on x = y = 0, bottom at z = 0) and build the links."""
    verts = np.concatenate([s.mesh.vertices for s in design.root + design.child])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    hinge = design.hinge_obj_m + shift
    to_child = shift - hinge  # object frame -> child link frame (the joint frame, axes unrotated)
    root = ArticulatedLink(
        design.root_name,
        translated_mesh(concat_meshes([s.mesh for s in design.root]), shift),
        [translated_mesh(p, shift) for s in design.root for p in s.parts],
    )
    child = ArticulatedLink(
        design.child_name,
        translated_mesh(concat_meshes([s.mesh for s in design.child]), to_child),
        [translated_mesh(p, to_child) for s in design.child for p in s.parts],
    )
    joint = ArticulatedJoint(design.joint_name, design.joint_type, root.name, child.name, translation_matrix(hinge),
                             design.axis_obj.astype(np.float64), float(design.lower), float(design.upper), 0.0)
    params = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in design.params.items()}
    return ArticulatedObject(
        family=family, seed=seed, params=params, links=[root, child], joints=[joint],
        interactable_joint=joint.name, closed=0.0, opening_sign=int(design.opening_sign),
        open_target=opening_target(joint.type, 0.0, design.opening_sign, joint.lower, joint.upper),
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
