"""The associated point of a hand pose (Dex1B section 3, "debias").

Heading direction: ``v = (m - c) / |m - c|`` with ``c`` the palm centre and ``m`` the midpoint of
the thumb tip and the middle fingertip, all in the world frame through the hand's forward
kinematics. The associated point is the object point closest to the half-line ``c + t v, t >= 0``.

Where the three points sit on a hand (decided once per hand from its description, see
docs/debias.md; :func:`heading_points`):

- palm centre: the area-weighted centroid of the palm link's collision surface (the named
  ``palm_link`` only, not the links fixed to it), in the palm link frame; the link origin when the
  palm link has no collision geometry;
- fingertip: the vertex of the finger's distal rigid body (the named tip link and every link joined
  to it by fixed joints) that is farthest from the body's proximal joint (the origin of the body's
  top link), in the tip link frame; the tip link origin when the body has no collision geometry.
  This is the end of the finger for every supported hand: the Shadow and LEAP distal links have
  their origin at the last joint (2 to 6 cm short of the tip), the Allegro tip link has its origin
  at the centre of the tip's hemisphere (12 mm short), and the Inspire and Ability tip links are
  empty frames at the tip (the rule lands within 8 mm of them).

The ray test (:func:`associated_point_index`): the distance of a point ``p`` to the half-line is
``|p - c - max(0, t) v|`` with ``t = (p - c) . v``; points behind the palm centre (t < 0) are
measured to ``c`` itself, so when no point lies in front the associated point is the point nearest
the palm centre. A ray that passes through the object comes as close to the far side's points as
to the near side's (with the plain nearest point, 25 to 55 % of the seed grasps got a point on the
far side), so the near side is picked first, with one band width ``near_side_band_m`` (default: the
cloud's median point spacing, see :func:`associate_grasps`):

1. candidates: the points within the band of the smallest distance ``d_min`` (those in front,
   t >= 0, when there is one; else the ones behind);
2. the near surface: the candidates within the band of the first candidate along the ray
   (smallest ``max(0, t)``);
3. the associated point: the near-surface point closest to the half-line; exact ties go to the
   lowest point index.

With a zero band this is the plain nearest point (ties: first along the ray, then lowest index).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pyarrow as pa
import torch

from dexdata.debias import schema
from dexdata.debias.objects import PointClouds
from dexdata.errors import AssetError, DexdataError, HandDescriptionError
from dexdata.grasp.schema import joint_names_of
from dexdata.hands.derived import reference_configuration
from dexdata.hands.folders import load_model_dir, MODEL_JSON
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import HandModel
from dexdata.hands.model import link_collision_mesh
from dexdata.hands.registry import HandSpec
from dexdata.hands.registry import load_hand

# default band of the near-side rule for bare tensors; grasp tables use the cloud's median point
# spacing at the row's scale instead (see associate_grasps)
NEAR_SIDE_BAND_M = 0.005
# a heading shorter than this (palm centre on the tip midpoint) has no direction
MIN_HEADING_M = 1e-6


@dataclass(frozen=True)
class HeadingPoints:
    """Where the palm centre and the two fingertips are on a hand, each in its own link's frame."""
    palm_link: str
    thumb_link: str
    middle_link: str
    palm_center_link_m: np.ndarray  # (3,) in the palm link frame
    thumb_tip_link_m: np.ndarray  # (3,) in the thumb tip link frame
    middle_tip_link_m: np.ndarray  # (3,) in the middle tip link frame
    palm_from: str  # "collision surface centroid" | "link origin"
    thumb_from: str  # "farthest body vertex from <link> origin" | "link origin"
    middle_from: str


def _check_links(spec: HandSpec, model: HandModel) -> None:
    for what, link in (("palm_link", spec.palm_link), ("thumb_tip", spec.thumb_tip),
                       ("middle_tip", spec.middle_tip)):
        if link not in model.links:
            raise HandDescriptionError(model.source_path, f"hand {spec.name!r}: {what} link {link!r} is not a "
                                                          f"link of the model (links: {sorted(model.links)})")


def _fixed_body(model: HandModel, link: str) -> tuple[str, list[str]]:
    """(top link, links) of the rigid body ``link`` belongs to: links joined by fixed joints."""
    by_child = {j.child: j for j in model.joints}
    children: dict[str, list] = {}
    for j in model.joints:
        children.setdefault(j.parent, []).append(j)
    top = link
    while top in by_child and by_child[top].kind == "fixed":
        top = by_child[top].parent
    body, stack = [top], [top]
    while stack:
        for j in children.get(stack.pop(), []):
            if j.kind == "fixed":
                body.append(j.child)
                stack.append(j.child)
    return top, body


def heading_points(spec: HandSpec, model: HandModel) -> HeadingPoints:
    """The palm centre and fingertip points of a hand from its collision geometry (module doc).

    Raises HandDescriptionError naming the description file when a named link is missing.
    """
    _check_links(spec, model)
    kin = HandKinematics(model, dtype=torch.float64)
    index = {n: i for i, n in enumerate(kin.link_names)}
    with torch.no_grad():
        pos, rot = (t[0].numpy() for t in kin.forward(reference_configuration(kin)))

    def to_link(link: str, points_model: np.ndarray) -> np.ndarray:
        return (points_model - pos[index[link]]) @ rot[index[link]]

    palm = link_collision_mesh(model, spec.palm_link)
    if len(palm.faces) and palm.area > 0:
        w = np.asarray(palm.area_faces, np.float64)
        palm_c = (np.asarray(palm.triangles_center) * w[:, None]).sum(0) / w.sum()
        palm_from = "collision surface centroid"
    else:
        palm_c, palm_from = np.zeros(3), "link origin"

    def tip(link: str) -> tuple[np.ndarray, str]:
        top, body = _fixed_body(model, link)
        verts = []
        for b in body:
            m = link_collision_mesh(model, b)
            if len(m.vertices):
                verts.append(np.asarray(m.vertices, np.float64) @ rot[index[b]].T + pos[index[b]])
        if not verts:
            return np.zeros(3), "link origin"
        v = np.concatenate(verts)
        far = v[int(np.argmax(np.linalg.norm(v - pos[index[top]], axis=1)))]
        return to_link(link, far[None])[0], f"farthest body vertex from {top} origin"

    thumb, thumb_from = tip(spec.thumb_tip)
    middle, middle_from = tip(spec.middle_tip)
    return HeadingPoints(spec.palm_link, spec.thumb_tip, spec.middle_tip, palm_c, thumb, middle,
                         palm_from, thumb_from, middle_from)


class HandHeading:
    """Forward kinematics of one hand plus its heading points; batched, torch float64.

    Args:
        spec: the hand's registry entry (names ``palm_link``, ``thumb_tip``, ``middle_tip``).
        model: the configured hand model.
        device: torch device of the FK.
    """
    def __init__(self, spec: HandSpec, model: HandModel, device: str | torch.device = "cpu"):
        self.spec = spec
        self.points = heading_points(spec, model)
        self.kin = HandKinematics(model, device=device, dtype=torch.float64)
        self.device = self.kin.device
        index = {n: i for i, n in enumerate(self.kin.link_names)}
        self._links = torch.tensor([index[self.points.palm_link], index[self.points.thumb_link],
                                    index[self.points.middle_link]], device=self.device)
        self._local = torch.as_tensor(np.stack([self.points.palm_center_link_m, self.points.thumb_tip_link_m,
                                                self.points.middle_tip_link_m]), dtype=torch.float64,
                                      device=self.device)  # (3, 3): palm, thumb, middle

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def joint_names(self) -> list[str]:
        """Actuated joints in the order :meth:`keypoints_world` expects them."""
        return list(self.kin.actuated_names)

    @classmethod
    def load(cls, hand_dir: str | Path, device: str | torch.device = "cpu") -> "HandHeading":
        """From a built hand asset folder ``assets/hands/<hand>`` (only its ``model`` step is read)."""
        model_dir = Path(hand_dir) / "model"
        if not (model_dir / MODEL_JSON).is_file():
            raise AssetError(model_dir / MODEL_JSON, "debias", "hand model not found (build the hand assets first)")
        spec, model, _ = load_model_dir(model_dir)
        return cls(spec, model, device)

    @classmethod
    def from_spec(cls, spec: HandSpec, device: str | torch.device = "cpu") -> "HandHeading":
        """From a registry entry (parses the description file)."""
        return cls(spec, load_hand(spec), device)

    def keypoints_world(self, root_pos_world_m: torch.Tensor, root_rot_world: torch.Tensor,
                        joint_pos_rad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Palm centre, thumb tip, middle tip (each (B, 3), m, world frame).

        ``root_pos_world_m`` (B, 3), ``root_rot_world`` (B, 3, 3), ``joint_pos_rad`` (B, A) in
        :attr:`joint_names` order.
        """
        pos, rot = self.kin.forward(joint_pos_rad, root_pos_world_m, root_rot_world)
        r = rot[:, self._links]  # (B, 3, 3, 3)
        p = torch.einsum("bkij,kj->bki", r, self._local) + pos[:, self._links]
        return p[:, 0], p[:, 1], p[:, 2]

    def rays_world(self, root_pos_world_m: torch.Tensor, root_rot_world: torch.Tensor,
                   joint_pos_rad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Ray origin = palm centre (B, 3) m, unit heading (B, 3), heading length (B,) m (world)."""
        palm, thumb, middle = self.keypoints_world(root_pos_world_m, root_rot_world, joint_pos_rad)
        v = 0.5 * (thumb + middle) - palm
        length = v.norm(dim=-1)
        return palm, v / length.clamp_min(MIN_HEADING_M)[:, None], length


def associated_point_index(ray_origin_m: torch.Tensor, ray_dir: torch.Tensor, points_m: torch.Tensor,
                           near_side_band_m: float = NEAR_SIDE_BAND_M,
                           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Index of the point closest to each half-line (the module doc gives the rule and its ties).

    Args:
        ray_origin_m: (B, 3) ray origins; ray_dir: (B, 3) unit directions (same frame as the points).
        points_m: (N, 3) points shared by every ray, or (B, N, 3) points per ray.
        near_side_band_m: band width of the near-side rule [m] (module doc; 0: plain nearest).

    Returns:
        index (B,) long, ray_distance_m (B,) distance of that point to its half-line, and
        along_ray_m (B,) its signed coordinate t along the ray (< 0: behind the origin).
    """
    if points_m.shape[-2] == 0:
        raise ValueError("no points to associate")
    if near_side_band_m < 0:
        raise ValueError(f"near_side_band_m must be >= 0, got {near_side_band_m}")
    rel = (points_m if points_m.dim() == 3 else points_m[None]) - ray_origin_m[:, None]  # (B, N, 3)
    t = (rel * ray_dir[:, None]).sum(-1)  # (B, N)
    tc = t.clamp_min(0.0)
    dist = (rel - tc[..., None] * ray_dir[:, None]).norm(dim=-1)  # (B, N) distance to the half-line
    d_min = dist.min(dim=1, keepdim=True).values
    eps = 1e-12
    inf = torch.tensor(float("inf"), dtype=dist.dtype, device=dist.device)
    band = dist <= d_min + near_side_band_m + eps
    # in-front candidates first (by t), then the ones behind (all at t = 0: the origin itself)
    band_front = band & (t >= 0)
    band = torch.where(band_front.any(dim=1, keepdim=True), band_front, band)
    # the near surface: candidates within the band of the first one along the ray
    t_key = torch.where(band, tc, inf)
    near = band & (tc <= t_key.min(dim=1, keepdim=True).values + near_side_band_m + eps)
    idx = torch.argmin(torch.where(near, dist, inf), dim=1)  # first index among exact ties
    b = torch.arange(len(idx), device=idx.device)
    return idx, dist[b, idx], t[b, idx]


# -- grasp tables ---------------------------------------------------------------------------------
POSE_COLUMNS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id", "object_pos_world_m",
                "object_quat_wxyz_world", "root_pos_world_m", "root_quat_wxyz_world", "joint_pos_rad")


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """(B, 4) quaternions w, x, y, z (normalised here) -> (B, 3, 3) rotations."""
    q = np.asarray(quat_wxyz, np.float64).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(-1, 3, 3)


def _vectors(table: pa.Table, column: str, width: int | None, where: str) -> np.ndarray:
    """(M, width) float64 array of a list column; DexdataError naming the first bad row."""
    values = table.column(column).to_pylist()
    widths = {len(v) if v is not None else -1 for v in values}
    if width is None:
        width = max(widths) if widths else 0
    for i, v in enumerate(values):
        a = np.asarray(v if v is not None else [np.nan], np.float64).reshape(-1)
        if a.shape[0] != width or not np.all(np.isfinite(a)):
            raise DexdataError(f"{where} row {i}: column {column!r} is not a finite {width}-vector: {v!r}")
    return np.asarray(values, np.float64).reshape(len(values), width)


def _scalars(table: pa.Table, column: str, where: str) -> np.ndarray:
    values = table.column(column).to_pylist()
    a = np.asarray([np.nan if v is None else v for v in values], np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if len(bad):
        raise DexdataError(f"{where} row {int(bad[0])}: column {column!r} is not finite: {values[bad[0]]!r}")
    return a


def grasp_arrays(grasps: pa.Table, hand: HandHeading, where: str = "grasp table") -> dict[str, np.ndarray]:
    """The pose columns of a grasp table (:mod:`dexdata.grasp.schema`) as checked numpy arrays.

    Joint values are reordered into ``hand.joint_names`` using the table's
    ``dexdata.joint_names`` metadata (or taken as they are when the table has none and the
    widths agree). Raises DexdataError naming ``where``, the row and the column for a missing
    column, a row of another hand, a non-finite or malformed pose, or a zero quaternion.
    """
    missing = [c for c in POSE_COLUMNS if c not in grasps.schema.names]
    if missing:
        raise DexdataError(f"{where}: missing column(s) {missing} (needed: {list(POSE_COLUMNS)})")
    hands = grasps.column("hand").to_pylist()
    other = sorted({h for h in hands if h != hand.name}, key=str)
    if other:
        raise DexdataError(f"{where}: rows of hand(s) {other}, expected only {hand.name!r} (one hand per call)")
    out = {
        "object_pos": _vectors(grasps, "object_pos_world_m", 3, where),
        "object_quat": _vectors(grasps, "object_quat_wxyz_world", 4, where),
        "root_pos": _vectors(grasps, "root_pos_world_m", 3, where),
        "root_quat": _vectors(grasps, "root_quat_wxyz_world", 4, where),
        "scale": _scalars(grasps, "scale_m", where),
    }
    for col in ("object_quat", "root_quat"):
        bad = np.flatnonzero(np.linalg.norm(out[col], axis=1) < 1e-9)
        if len(bad):
            raise DexdataError(f"{where} row {int(bad[0])}: column {col.replace('_quat', '_quat_wxyz_world')!r} "
                               "is a zero quaternion")
    bad = np.flatnonzero(~(out["scale"] > 0))
    if len(bad):
        raise DexdataError(f"{where} row {int(bad[0])}: scale_m must be positive, got {out['scale'][bad[0]]}")
    q = _vectors(grasps, "joint_pos_rad", None, where) if grasps.num_rows else np.zeros((0, len(hand.joint_names)))
    try:
        names = joint_names_of(grasps.schema).get(hand.name)
    except ValueError:
        names = None
    if names is not None:
        lacking = [a for a in hand.joint_names if a not in names]
        if lacking:
            raise DexdataError(f"{where}: the table's joint names for {hand.name!r} lack {lacking}")
        if q.shape[1] != len(names):
            raise DexdataError(f"{where}: joint_pos_rad has {q.shape[1]} values per row, the metadata names "
                               f"{len(names)} joints")
        q = q[:, [names.index(a) for a in hand.joint_names]]
    elif q.shape[1] != len(hand.joint_names):
        raise DexdataError(f"{where}: joint_pos_rad has {q.shape[1]} values per row, hand {hand.name!r} has "
                           f"{len(hand.joint_names)} actuated joints {hand.joint_names}")
    out["q"] = q
    return out


def associate_grasps(grasps: pa.Table, clouds: PointClouds | Sequence[str | Path], hand: HandHeading,
                     near_side_band_m: float | None = None, batch_size: int = 2048,
                     where: str = "grasp table") -> pa.Table:
    """The associated point of every grasp of a grasp table (:data:`schema.ASSOCIATED`, same row order).

    Args:
        grasps: rows of one hand with the grasp-table pose columns (world frame; see
            :mod:`dexdata.grasp.schema`).
        clouds: the objects' point clouds (or their ``assets/objects/<id>`` folders).
        hand: the hand's :class:`HandHeading`.
        near_side_band_m: see :func:`associated_point_index`; None (the default): the cloud's median
            nearest-neighbour spacing at the row's scale (about 5 mm for 1024 points at 8 cm), so
            that the surface facing the hand wins over a far-side point just as close to the ray.
        batch_size: grasps per distance evaluation (memory: batch x N x 3 doubles).

    The ray is computed in the world frame and moved into the object frame at the row's scale
    (``o_obj = R^T (o_world - t)``, ``v_obj = R^T v_world``), where the unit cloud times ``scale_m``
    lives; distances are the same in both frames. Raises DexdataError for bad rows (see
    :func:`grasp_arrays`), an object not among the clouds, or a degenerate heading; AssetError for
    a missing or malformed point cloud.
    """
    if not isinstance(clouds, PointClouds):
        clouds = PointClouds(clouds)
    arr = grasp_arrays(grasps, hand, where)
    n = grasps.num_rows
    object_ids = grasps.column("object_id").to_pylist()
    for i, oid in enumerate(object_ids):
        if oid not in clouds:
            clouds.unit(oid, f"{where} row {i}")  # raises, naming the row
    f64 = dict(dtype=torch.float64, device=hand.device)
    origin = np.zeros((n, 3))
    heading = np.zeros((n, 3))
    with torch.no_grad():
        for s in range(0, n, batch_size):
            sl = slice(s, min(n, s + batch_size))
            o, v, length = hand.rays_world(torch.as_tensor(arr["root_pos"][sl], **f64),
                                           torch.as_tensor(quat_wxyz_to_matrix(arr["root_quat"][sl]), **f64),
                                           torch.as_tensor(arr["q"][sl], **f64))
            short = torch.nonzero(length < MIN_HEADING_M).flatten()
            if len(short):
                raise DexdataError(f"{where} row {s + int(short[0])}: heading undefined (palm centre on the "
                                   "thumb/middle tip midpoint)")
            origin[sl], heading[sl] = o.cpu().numpy(), v.cpu().numpy()
    obj_rot = quat_wxyz_to_matrix(arr["object_quat"]) if n else np.zeros((0, 3, 3))
    o_obj = np.einsum("bji,bj->bi", obj_rot, origin - arr["object_pos"])  # R^T (o - t)
    v_obj = np.einsum("bji,bj->bi", obj_rot, heading)
    index = np.zeros(n, np.int64)
    ray_dist = np.zeros(n)
    along = np.zeros(n)
    point_obj = np.zeros((n, 3))
    groups: dict[tuple[str, float], list[int]] = {}
    for i, (oid, s) in enumerate(zip(object_ids, arr["scale"])):
        groups.setdefault((oid, float(s)), []).append(i)
    with torch.no_grad():
        for (oid, s), rows in groups.items():
            pts = clouds.unit(oid)[:, :3] * s
            band = clouds.unit_spacing(oid) * s if near_side_band_m is None else float(near_side_band_m)
            pts_t = torch.as_tensor(pts, **f64)
            rows_a = np.asarray(rows)
            for c in range(0, len(rows_a), batch_size):
                r = rows_a[c:c + batch_size]
                idx, d, t = associated_point_index(torch.as_tensor(o_obj[r], **f64),
                                                   torch.as_tensor(v_obj[r], **f64), pts_t, band)
                index[r] = idx.cpu().numpy()
                ray_dist[r] = d.cpu().numpy()
                along[r] = t.cpu().numpy()
                point_obj[r] = pts[index[r]]
    cols = {
        "object_id": object_ids,
        "scale_m": arr["scale"].tolist(),
        "pose_id": grasps.column("pose_id").to_pylist(),
        "hand": grasps.column("hand").to_pylist(),
        "grasp_id": grasps.column("grasp_id").to_pylist(),
        "point_index": index.astype(np.int32).tolist(),
        "ray_distance_m": ray_dist.tolist(),
        "along_ray_m": along.tolist(),
        "point_obj_m": point_obj.tolist(),
        "palm_center_world_m": origin.tolist(),
        "heading_world": heading.tolist(),
    }
    return schema.to_table(cols, schema.ASSOCIATED)


def point_indices_by_object(associated: pa.Table | Iterable[dict]) -> dict[str, np.ndarray]:
    """object id -> (M,) associated point indices of its grasps (from an :data:`ASSOCIATED` table)."""
    if isinstance(associated, pa.Table):
        ids = associated.column("object_id").to_pylist()
        idx = associated.column("point_index").to_pylist()
    else:
        rows = list(associated)
        ids, idx = [r["object_id"] for r in rows], [r["point_index"] for r in rows]
    out: dict[str, list[int]] = {}
    for o, i in zip(ids, idx):
        out.setdefault(o, []).append(int(i))
    return {o: np.asarray(v, np.int64) for o, v in sorted(out.items())}
