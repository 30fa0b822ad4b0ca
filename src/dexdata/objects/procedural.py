"""Procedural objects that ship with the code: nothing is downloaded.

Every family is built as a single closed, consistently wound (outward) triangle surface *by
construction* (surfaces of revolution with poles, parametric grids, prisms, convex hulls), so no
boolean engine is needed. The mug handle is a swept tube whose two end loops are the boundaries of
two patches cut out of the cup's outer wall: the result is one genus-1 watertight surface.

Sizes are in arbitrary units of roughly 0.02-0.2 (they look like metres); the pipeline normalises
every object later. All randomness comes from the ``numpy.random.Generator`` passed in; the same
spec gives bit-identical vertices on every run.

Public API:
    FAMILIES
    generate(family, rng) -> trimesh.Trimesh
    procedural_specs(count, families, seed) -> list[dict]
    make_object(spec) -> trimesh.Trimesh
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from dexdata.seeding import derive_seed

__all__ = ["FAMILIES", "generate", "procedural_specs", "make_object"]


# --------------------------------------------------------------------------------------------
# construction helpers
# --------------------------------------------------------------------------------------------


def _quads_to_tris(quads: np.ndarray) -> np.ndarray:
    """(Q, 4) quads (a, b, c, d) in winding order -> (2Q, 3) triangles."""
    quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=0)


def _finish(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Build the mesh without processing (exact vertices) and orient it outward."""
    mesh = trimesh.Trimesh(
        vertices=np.ascontiguousarray(vertices, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int64),
        process=False,
    )
    if mesh.volume < 0.0:
        mesh = trimesh.Trimesh(
            vertices=mesh.vertices, faces=np.ascontiguousarray(mesh.faces[:, ::-1]), process=False
        )
    return mesh


def _revolve_faces(n_rings: int, n_seg: int, skip: set[tuple[int, int]] | None = None):
    """Faces of a surface of revolution with a pole at each end.

    Vertex layout: 0 = first pole, 1 + r * n_seg + j = ring r (0..n_rings-1), angle j,
    1 + n_rings * n_seg = last pole. ``skip`` holds (ring, column) quads to leave out.

    Returns (F, 3) faces; the winding is fixed later by :func:`_finish`.
    """
    j = np.arange(n_seg)
    jn = (j + 1) % n_seg
    last = 1 + n_rings * n_seg
    tris = [np.stack([np.zeros(n_seg, np.int64), 1 + jn, 1 + j], axis=1)]
    quads = []
    for r in range(n_rings - 1):
        a = 1 + r * n_seg
        b = 1 + (r + 1) * n_seg
        q = np.stack([a + j, a + jn, b + jn, b + j], axis=1)
        if skip:
            keep = [(r, int(c)) not in skip for c in j]
            q = q[np.asarray(keep)]
        quads.append(q)
    a = 1 + (n_rings - 1) * n_seg
    tris.append(np.stack([np.full(n_seg, last, np.int64), a + j, a + jn], axis=1))
    faces = np.concatenate(tris + [_quads_to_tris(np.concatenate(quads, axis=0))], axis=0)
    return faces


def _revolve_vertices(profile_rz: np.ndarray, n_seg: int, angle_offset: float = 0.0) -> np.ndarray:
    """Vertices of the revolved profile (K, 2) of (radius, z); profile[0] and profile[-1] have
    radius 0 (the poles), all others radius > 0. Returns (2 + (K-2) * n_seg, 3)."""
    profile_rz = np.asarray(profile_rz, dtype=np.float64)
    theta = angle_offset + 2.0 * np.pi * np.arange(n_seg) / n_seg
    ring = profile_rz[1:-1]
    x = ring[:, :1] * np.cos(theta)[None, :]
    y = ring[:, :1] * np.sin(theta)[None, :]
    z = np.repeat(ring[:, 1:2], n_seg, axis=1)
    body = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    return np.concatenate(
        [[[0.0, 0.0, profile_rz[0, 1]]], body, [[0.0, 0.0, profile_rz[-1, 1]]]], axis=0
    )


def _revolve(profile_rz: np.ndarray, n_seg: int = 48) -> trimesh.Trimesh:
    """Closed surface of revolution of a (K, 2) (radius, z) profile from pole to pole."""
    profile_rz = np.asarray(profile_rz, dtype=np.float64)
    verts = _revolve_vertices(profile_rz, n_seg)
    faces = _revolve_faces(len(profile_rz) - 2, n_seg)
    return _finish(verts, faces)


def _subdivide_to(mesh: trimesh.Trimesh, min_faces: int = 500) -> trimesh.Trimesh:
    """Loop-free midpoint subdivision (flat, shape-preserving) until ``min_faces`` is reached."""
    v, f = mesh.vertices, mesh.faces
    while len(f) < min_faces:
        v, f = trimesh.remesh.subdivide(v, f)
    return _finish(v, f)


def _prism(polygon_xy: np.ndarray, center_xy: np.ndarray, thickness: float) -> trimesh.Trimesh:
    """Extrude a simple CCW polygon (P, 2) along z in [0, thickness].

    The caps are fanned from ``center_xy``, which must lie in the polygon's kernel (every edge
    visible from it), so no triangulation library (shapely) is needed.
    """
    poly = np.asarray(polygon_xy, dtype=np.float64)
    p = len(poly)
    bottom = np.column_stack([poly, np.zeros(p)])
    top = np.column_stack([poly, np.full(p, thickness)])
    c_bot = [center_xy[0], center_xy[1], 0.0]
    c_top = [center_xy[0], center_xy[1], thickness]
    verts = np.concatenate([bottom, top, [c_bot, c_top]], axis=0)
    i = np.arange(p)
    inext = (i + 1) % p
    cb, ct = 2 * p, 2 * p + 1
    cap_bot = np.stack([np.full(p, cb), inext, i], axis=1)
    cap_top = np.stack([np.full(p, ct), p + i, p + inext], axis=1)
    sides = _quads_to_tris(np.stack([i, inext, p + inext, p + i], axis=1))
    return _finish(verts, np.concatenate([cap_bot, cap_top, sides], axis=0))


def _arc(r0: float, z0: float, r1: float, z1: float, n: int, *, bulge: float) -> np.ndarray:
    """n points (excluding the start, including the end) on a smooth curve from (r0,z0) to
    (r1,z1); ``bulge`` in [0,1] blends a straight line (0) with a quarter-ellipse (1)."""
    t = np.linspace(0.0, 1.0, n + 1)[1:]
    a = 0.5 * np.pi * t
    # quarter ellipse that leaves (r0, z0) vertically and arrives horizontally
    r_e = r0 + (r1 - r0) * (1.0 - np.cos(a))
    z_e = z0 + (z1 - z0) * np.sin(a)
    r_l = r0 + (r1 - r0) * t
    z_l = z0 + (z1 - z0) * t
    return np.column_stack([(1 - bulge) * r_l + bulge * r_e, (1 - bulge) * z_l + bulge * z_e])


# --------------------------------------------------------------------------------------------
# families
# --------------------------------------------------------------------------------------------


def _box(rng: np.random.Generator) -> trimesh.Trimesh:
    extents = rng.uniform(0.03, 0.15, size=3)
    return _subdivide_to(trimesh.creation.box(extents=extents), 500)


def _cylinder(rng: np.random.Generator) -> trimesh.Trimesh:
    radius = rng.uniform(0.015, 0.06)
    height = rng.uniform(0.03, 0.2)
    n_wall = 12
    cap = np.column_stack([np.array([0.0, 0.35, 0.7, 1.0]) * radius, np.zeros(4)])
    wall = np.column_stack([np.full(n_wall - 1, radius), np.linspace(0, height, n_wall)[1:]])
    top = np.column_stack([np.array([0.7, 0.35, 0.0]) * radius, np.full(3, height)])
    return _revolve(np.concatenate([cap, wall, top]), n_seg=40)


def _sphere(rng: np.random.Generator) -> trimesh.Trimesh:
    radius = rng.uniform(0.02, 0.08)
    axes = radius * rng.uniform(0.7, 1.3, size=3)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return _finish(sphere.vertices * axes[None, :], sphere.faces)


def _capsule(rng: np.random.Generator) -> trimesh.Trimesh:
    radius = rng.uniform(0.01, 0.05)
    length = rng.uniform(0.5, 4.0) * radius  # cylindrical part
    n_cap = 10
    a = np.linspace(-0.5 * np.pi, 0.0, n_cap + 1)
    bottom = np.column_stack([radius * np.cos(a), radius * np.sin(a)])
    top = np.column_stack([radius * np.cos(-a[::-1]), length + radius * np.sin(-a[::-1])])
    mid = np.column_stack([np.full(4, radius), np.linspace(0, length, 6)[1:-1]])
    profile = np.concatenate([bottom, mid, top])
    profile[0, 0] = profile[-1, 0] = 0.0
    return _revolve(profile, n_seg=40)


def _cone(rng: np.random.Generator) -> trimesh.Trimesh:
    r_bottom = rng.uniform(0.02, 0.07)
    height = rng.uniform(0.03, 0.15)
    truncated = rng.uniform() < 0.6
    r_top = r_bottom * rng.uniform(0.1, 0.7) if truncated else 0.0
    n_wall = 12
    cap = np.column_stack([np.array([0.0, 0.35, 0.7, 1.0]) * r_bottom, np.zeros(4)])
    t = np.linspace(0.0, 1.0, n_wall + 1)[1:]
    wall = np.column_stack([r_bottom + (r_top - r_bottom) * t, height * t])
    if truncated:
        top = np.column_stack([np.array([0.6, 0.3, 0.0]) * r_top, np.full(3, height)])
        profile = np.concatenate([cap, wall, top])
    else:
        profile = np.concatenate([cap, wall])  # last wall point is the apex (radius 0)
    return _revolve(profile, n_seg=40)


def _torus(rng: np.random.Generator) -> trimesh.Trimesh:
    r_major = rng.uniform(0.025, 0.08)
    r_minor = r_major * rng.uniform(0.15, 0.5)
    squash = rng.uniform(0.7, 1.3)  # elliptic tube section
    n_u, n_v = 48, 20
    u = 2 * np.pi * np.arange(n_u) / n_u
    v = 2 * np.pi * np.arange(n_v) / n_v
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rr = r_major + r_minor * np.cos(vv)
    verts = np.stack([rr * np.cos(uu), rr * np.sin(uu), squash * r_minor * np.sin(vv)], -1)
    i = np.arange(n_u)[:, None]
    j = np.arange(n_v)[None, :]
    idx = lambda a, b: (a % n_u) * n_v + (b % n_v)  # noqa: E731
    quads = np.stack(
        [idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)], axis=-1
    ).reshape(-1, 4)
    return _finish(verts.reshape(-1, 3), _quads_to_tris(quads))


def _bottle(rng: np.random.Generator) -> trimesh.Trimesh:
    r_body = rng.uniform(0.02, 0.05)
    h_body = r_body * rng.uniform(1.5, 4.0)
    r_neck = r_body * rng.uniform(0.25, 0.5)
    h_shoulder = r_body * rng.uniform(0.4, 1.2)
    h_neck = r_body * rng.uniform(0.6, 1.5)
    r_lip = r_neck * rng.uniform(1.0, 1.2)
    h_lip = r_neck * 0.3
    fillet = 0.1 * r_body
    pts = [(0.0, 0.0), (0.5 * r_body, 0.0), (r_body - fillet, 0.0)]
    pts += [tuple(p) for p in _arc(r_body - fillet, 0.0, r_body, fillet, 3, bulge=1.0)]
    pts += [(r_body, z) for z in np.linspace(fillet, h_body, 8)[1:]]
    # shoulder: from (r_body, h_body) curving in to (r_neck, h_body + h_shoulder)
    t = np.linspace(0.0, 1.0, 9)[1:]
    s = 0.5 - 0.5 * np.cos(np.pi * t)  # smooth S-curve in radius
    pts += [(r_body + (r_neck - r_body) * si, h_body + h_shoulder * ti) for si, ti in zip(s, t)]
    z_neck0 = h_body + h_shoulder
    pts += [(r_neck, z) for z in np.linspace(z_neck0, z_neck0 + h_neck, 5)[1:]]
    z_lip = z_neck0 + h_neck
    pts += [(r_lip, z_lip), (r_lip, z_lip + h_lip), (0.6 * r_lip, z_lip + h_lip), (0.0, z_lip + h_lip)]
    return _revolve(np.asarray(pts), n_seg=40)


def _bowl(rng: np.random.Generator) -> trimesh.Trimesh:
    r_rim = rng.uniform(0.04, 0.1)
    height = r_rim * rng.uniform(0.35, 0.8)
    r_base = r_rim * rng.uniform(0.2, 0.5)
    wall = r_rim * rng.uniform(0.05, 0.1)
    bottom = wall * rng.uniform(1.0, 1.5)
    n = 14
    a = np.linspace(0.0, 0.5 * np.pi, n + 1)
    outer = np.column_stack(
        [r_base + (r_rim - r_base) * np.sin(a), height * (1.0 - np.cos(a))]
    )
    r_base_in = r_base * 0.8
    r_rim_in = r_rim - wall
    inner = np.column_stack(
        [
            r_base_in + (r_rim_in - r_base_in) * np.sin(a[::-1]),
            bottom + (height - bottom) * (1.0 - np.cos(a[::-1])),
        ]
    )
    profile = np.concatenate(
        [
            [[0.0, 0.0], [0.5 * r_base, 0.0]],
            outer,
            inner,
            [[0.5 * r_base_in, bottom], [0.0, bottom]],
        ]
    )
    return _revolve(profile, n_seg=48)


def _mug(rng: np.random.Generator) -> trimesh.Trimesh:
    """Cup (revolved thick shell) + handle tube welded onto two patches of the outer wall."""
    radius = rng.uniform(0.03, 0.05)
    height = radius * rng.uniform(1.6, 2.6)
    wall = radius * rng.uniform(0.06, 0.1)
    bottom = wall * rng.uniform(1.0, 1.6)
    n_seg = 48
    dtheta = 2 * np.pi / n_seg
    # handle geometry (in the x-z plane, at angle 0)
    reach = radius * rng.uniform(0.5, 0.8)  # how far the handle sticks out
    z_mid = height * rng.uniform(0.45, 0.55)
    half_span = height * rng.uniform(0.25, 0.33)  # half the vertical distance between roots
    half_row = radius * rng.uniform(0.09, 0.13)  # half height of the attachment patch
    z_up, z_lo = z_mid + half_span, z_mid - half_span
    tube_a = radius * np.sin(1.5 * dtheta)  # half width of the patch (3 columns)
    tube_b = half_row * rng.uniform(0.8, 1.0)

    # outer wall ring heights: a regular grid plus the four patch edges, none inside a patch
    grid = list(np.linspace(0.0, height, 16))
    edges = [z_lo - half_row, z_lo + half_row, z_up - half_row, z_up + half_row]
    margin = 0.25 * half_row
    grid = [z for z in grid if all(abs(z - e) > margin for e in edges)]
    grid = [z for z in grid if not (z_lo - half_row < z < z_lo + half_row)]
    grid = [z for z in grid if not (z_up - half_row < z < z_up + half_row)]
    if grid[0] != 0.0:
        grid = [0.0] + grid
    if grid[-1] != height:
        grid = grid + [height]
    wall_z = np.array(sorted(set(grid) | set(edges)))
    profile = [(0.0, 0.0), (0.5 * radius, 0.0)]
    profile += [(radius, z) for z in wall_z]
    inner_z = np.linspace(height, bottom, 10)
    profile += [(radius - wall, z) for z in inner_z]
    profile += [(0.5 * (radius - wall), bottom), (0.0, bottom)]
    profile = np.asarray(profile)

    # ring index r of profile point k is k - 1; the wall ring of height z is found by search
    def ring_of(z: float) -> int:
        k = int(np.argmin(np.abs(wall_z - z)))
        return 1 + k  # profile index 2 + k -> ring index (2 + k) - 1

    cols = [n_seg - 2, n_seg - 1, 0, 1]  # vertex columns; quads of columns n-2, n-1, 0
    hole_cols = [(n_seg - 2), (n_seg - 1), 0]
    r_lo, r_up = ring_of(z_lo - half_row), ring_of(z_up - half_row)
    skip = {(r_lo, c) for c in hole_cols} | {(r_up, c) for c in hole_cols}
    # half-step angle offset: vertex column j sits at (j + 0.5) * dtheta, so columns n-2, n-1, 0, 1
    # are at -1.5, -0.5, +0.5, +1.5 steps and the patch is symmetric about y = 0
    verts = _revolve_vertices(profile, n_seg, angle_offset=0.5 * dtheta)
    faces = [_revolve_faces(len(profile) - 2, n_seg, skip=skip)]

    def vid(r: int, j: int) -> int:
        return 1 + r * n_seg + j

    def hole_loop(r: int, z_c: float, down: bool) -> tuple[np.ndarray, np.ndarray]:
        ids = [vid(r, j) for j in cols] + [vid(r + 1, j) for j in cols]
        pts = verts[ids]
        dz = pts[:, 2] - z_c
        if down:
            dz = -dz
        ang = np.arctan2(dz, pts[:, 1])
        order = np.argsort(ang)
        return np.asarray(ids)[order], np.column_stack([pts[order, 1], dz[order]])

    up_ids, up_off = hole_loop(r_up, z_up, down=False)
    lo_ids, lo_off = hole_loop(r_lo, z_lo, down=True)
    n_loop = len(up_ids)
    phi = np.arctan2(up_off[:, 1], up_off[:, 0])
    ellipse = np.column_stack([tube_a * np.cos(phi), tube_b * np.sin(phi)])

    n_rings = 18
    s = np.linspace(0.0, 1.0, n_rings + 2)[1:-1]
    rings = []
    for si in s:
        c = np.array([radius + reach * np.sin(np.pi * si), 0.0, z_mid + half_span * np.cos(np.pi * si)])
        tangent = np.array([np.cos(np.pi * si) * reach, 0.0, -np.sin(np.pi * si) * half_span])
        tangent /= np.linalg.norm(tangent)
        y_axis = np.array([0.0, 1.0, 0.0])
        n_axis = np.cross(tangent, y_axis)
        w = min(1.0, min(si, 1.0 - si) / 0.15)
        w = w * w * (3 - 2 * w)
        end_off = up_off if si < 0.5 else lo_off
        off = (1.0 - w) * end_off + w * ellipse
        rings.append(c[None, :] + off[:, :1] * y_axis[None, :] + off[:, 1:2] * n_axis[None, :])
    base = len(verts)
    verts = np.concatenate([verts] + rings, axis=0)
    ring_ids = [up_ids] + [base + n_loop * i + np.arange(n_loop) for i in range(n_rings)] + [lo_ids]
    k = np.arange(n_loop)
    kn = (k + 1) % n_loop
    quads = []
    for a_ids, b_ids in zip(ring_ids[:-1], ring_ids[1:]):
        quads.append(np.stack([a_ids[k], a_ids[kn], b_ids[kn], b_ids[k]], axis=1))
    faces.append(_quads_to_tris(np.concatenate(quads)))
    return _finish(verts, np.concatenate(faces))


def _l_shape(rng: np.random.Generator) -> trimesh.Trimesh:
    a = rng.uniform(0.05, 0.15)  # long leg length (x)
    b = rng.uniform(0.04, 0.12)  # short leg length (y)
    t = min(a, b) * rng.uniform(0.2, 0.5)  # leg width
    depth = rng.uniform(0.01, 0.05)
    poly = np.array([(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)], dtype=np.float64)
    mesh = _prism(poly, np.array([0.5 * t, 0.5 * t]), depth)
    return _subdivide_to(mesh, 500)


def _t_shape(rng: np.random.Generator) -> trimesh.Trimesh:
    w = rng.uniform(0.03, 0.08)  # half width of the bar
    h = rng.uniform(0.05, 0.15)  # total height
    t = h * rng.uniform(0.15, 0.35)  # bar thickness
    s = w * rng.uniform(0.15, 0.5)  # half width of the stem
    depth = rng.uniform(0.01, 0.05)
    y0 = h - t
    poly = np.array(
        [(-s, 0), (s, 0), (s, y0), (w, y0), (w, h), (-w, h), (-w, y0), (-s, y0)], dtype=np.float64
    )
    mesh = _prism(poly, np.array([0.0, y0 + 0.5 * t]), depth)
    return _subdivide_to(mesh, 500)


def _convex_hull(rng: np.random.Generator) -> trimesh.Trimesh:
    n_points = int(rng.integers(12, 60))
    scales = rng.uniform(0.02, 0.07, size=3)
    points = rng.normal(size=(n_points, 3)) * scales[None, :]
    hull = trimesh.convex.convex_hull(points)
    return _subdivide_to(_finish(hull.vertices, hull.faces), 500)


def _superquadric(rng: np.random.Generator) -> trimesh.Trimesh:
    e1, e2 = rng.uniform(0.2, 1.5, size=2)
    axes = rng.uniform(0.02, 0.07, size=3)
    n_eta, n_omega = 30, 48

    def spow(x: np.ndarray, e: float) -> np.ndarray:
        return np.sign(x) * np.abs(x) ** e

    eta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_eta + 1)[1:-1]  # rings, poles excluded
    omega = 2 * np.pi * np.arange(n_omega) / n_omega
    ce, se = spow(np.cos(eta), e1), spow(np.sin(eta), e1)
    co, so = spow(np.cos(omega), e2), spow(np.sin(omega), e2)
    x = axes[0] * ce[:, None] * co[None, :]
    y = axes[1] * ce[:, None] * so[None, :]
    z = axes[2] * np.repeat(se[:, None], n_omega, axis=1)
    body = np.stack([x, y, z], -1).reshape(-1, 3)
    verts = np.concatenate([[[0.0, 0.0, -axes[2]]], body, [[0.0, 0.0, axes[2]]]])
    faces = _revolve_faces(len(eta), n_omega)
    return _finish(verts, faces)


_BUILDERS: dict[str, Callable[[np.random.Generator], trimesh.Trimesh]] = {
    "box": _box,
    "cylinder": _cylinder,
    "sphere": _sphere,
    "capsule": _capsule,
    "cone": _cone,
    "torus": _torus,
    "bottle": _bottle,
    "mug": _mug,
    "bowl": _bowl,
    "l_shape": _l_shape,
    "t_shape": _t_shape,
    "convex_hull": _convex_hull,
    "superquadric": _superquadric,
}

FAMILIES: tuple[str, ...] = tuple(_BUILDERS)


def _check_family(family: str) -> None:
    if family not in _BUILDERS:
        raise ValueError(
            f"unknown procedural family {family!r}; valid families: {', '.join(FAMILIES)}"
        )


def generate(family: str, rng: np.random.Generator) -> trimesh.Trimesh:
    """One random object of ``family`` (watertight, outward winding, positive volume).

    Args:
        family: one of :data:`FAMILIES`.
        rng: the only source of randomness (sizes, proportions).

    Returns:
        A ``trimesh.Trimesh`` with 500-5000 faces, in units of roughly metres (0.02-0.2).

    Raises:
        ValueError: unknown family.
    """
    _check_family(family)
    return _BUILDERS[family](rng)


def procedural_specs(count: int, families: Sequence[str] | None, seed: int) -> list[dict]:
    """Deterministic list of ``count`` specs cycling through ``families`` (default all).

    Each spec is ``{"object_id": "proc-<family>-<index:04d>", "family": str, "seed": int}``
    where ``seed = derive_seed(seed, "procedural", index)``.
    """
    if count < 0:
        raise ValueError(f"procedural count must be >= 0, got {count}")
    fams = list(FAMILIES if families is None else families)
    if not fams:
        raise ValueError("procedural families list is empty; valid families: " + ", ".join(FAMILIES))
    for fam in fams:
        _check_family(fam)
    return [
        {
            "object_id": f"proc-{fams[i % len(fams)]}-{i:04d}",
            "family": fams[i % len(fams)],
            "seed": derive_seed(seed, "procedural", i),
        }
        for i in range(count)
    ]


def make_object(spec: dict) -> trimesh.Trimesh:
    """Build the object of one spec from :func:`procedural_specs` (bit-identical every run)."""
    return generate(spec["family"], np.random.default_rng(int(spec["seed"])))
