"""Debias for the articulation task: associated points on the moving part, conditions in its handle region.

The lift's rules (:mod:`dexdata.debias.conditions`) over an articulated object's cloud
(:class:`dexdata.grasp.articulation.ArticulatedCloud`, closed, object frame = world frame):

1. the associated point of a key pose is the *moving part's* point closest to the hand's heading
   ray (:func:`dexdata.debias.associate.associated_point_index` over the part's points only), so
   every count lands on the part the hand operates;
2. the condition candidates of an object are its part points within ``handle_radius_m`` of the
   handle point (``interactable.handle_pos_obj_m``; all part points when none is that close);
3. objects get proposals inversely to their successes (:func:`allocate_proposals`), and each
   proposal a candidate drawn with probability inversely proportional to its count
   (:func:`inverse_frequency_probabilities`).

One ``numpy.random.Generator`` is consumed in a fixed order (objects by id), so the same inputs and
seed give the same rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pyarrow as pa
import torch

from dexdata.debias.associate import HandHeading, associated_point_index, quat_wxyz_to_matrix
from dexdata.debias.frequency import allocate_proposals, inverse_frequency_probabilities, point_counts
from dexdata.debias.objects import median_point_spacing
from dexdata.errors import ConfigError, DexdataError
from dexdata.grasp.articulation import ArticulatedCloud

HANDLE_RADIUS_M = 0.06


@dataclass(frozen=True)
class ArticulationDebiasParams:
    """The lift's smoothing and floor (``generate.debias``) and the handle region's radius."""
    point_smoothing: float = 1.0
    object_smoothing: float = 1.0
    min_proposals_per_object: int = 1
    handle_radius_m: float = HANDLE_RADIUS_M

    def __post_init__(self):
        r = self.handle_radius_m
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not np.isfinite(r) or r <= 0:
            raise ConfigError(f"generate.articulation.handle_radius_m: expected a positive number, got {r!r}")

    @staticmethod
    def from_config(debias: Mapping[str, Any] | None, handle_radius_m: float = HANDLE_RADIUS_M
                    ) -> "ArticulationDebiasParams":
        """From ``generate.debias`` (its lift-only keys ignored) and the handle radius."""
        d = dict(debias or {})
        keys = ("point_smoothing", "object_smoothing", "min_proposals_per_object")
        return ArticulationDebiasParams(**{k: d[k] for k in keys if k in d}, handle_radius_m=float(handle_radius_m))


def associate_articulated(table: pa.Table, clouds: Mapping[str, ArticulatedCloud], hand: HandHeading,
                          where: str = "articulation key poses") -> np.ndarray:
    """(M,) the associated point of every key pose: a row of its object's cloud on the moving part."""
    n = table.num_rows
    if not n:
        return np.zeros(0, np.int64)
    ids = table.column("object_id").to_pylist()
    unknown = sorted(set(ids) - set(clouds))
    if unknown:
        raise DexdataError(f"{where}: articulated objects {unknown[:3]} are not among the inputs")
    f64 = dict(dtype=torch.float64, device=hand.device)
    pos = np.asarray(table.column("root_pos_world_m").to_pylist(), float).reshape(n, 3)
    rot = quat_wxyz_to_matrix(np.asarray(table.column("root_quat_wxyz_world").to_pylist(), float).reshape(n, 4))
    q = np.asarray(table.column("joint_pos_rad").to_pylist(), float).reshape(n, -1)
    with torch.no_grad():
        origin, heading, _ = hand.rays_world(torch.as_tensor(pos, **f64), torch.as_tensor(rot, **f64),
                                             torch.as_tensor(q, **f64))
    out = np.zeros(n, np.int64)
    for oid in sorted(set(ids)):
        rows = np.flatnonzero(np.asarray(ids) == oid)
        cloud = clouds[oid]
        part = cloud.part_index
        pts = cloud.points_obj_m[part]
        with torch.no_grad():
            idx, _, _ = associated_point_index(origin[rows], heading[rows], torch.as_tensor(pts, **f64),
                                               median_point_spacing(pts))
        out[rows] = part[idx.cpu().numpy()]
    return out


def handle_candidates(cloud: ArticulatedCloud, handle_pos_obj_m, radius_m: float) -> np.ndarray:
    """(N,) mask: the moving part's points within ``radius_m`` of the handle point (every part
    point when none is)."""
    near = np.linalg.norm(cloud.points_obj_m - np.asarray(handle_pos_obj_m, float), axis=1) <= radius_m
    mask = cloud.on_part & near
    return mask if mask.any() else cloud.on_part.copy()


def articulation_conditions(point_index_by_object: Mapping[str, np.ndarray], clouds: Mapping[str, ArticulatedCloud],
                            interactables: Mapping[str, dict], num_proposals: int, rng: np.random.Generator,
                            params: ArticulationDebiasParams = ArticulationDebiasParams()) -> list[dict]:
    """``num_proposals`` condition rows (object id order): ``object_id``, ``point_index``,
    ``point_count``, ``point_probability``, ``object_successes``, ``object_proposals``,
    ``proposal_id``. ``point_index_by_object``: the stored associated points of the dataset's key
    poses (objects without any count as 0 successes)."""
    objects = sorted(clouds)
    if num_proposals and not objects:
        raise DexdataError(f"cannot place {num_proposals} articulation proposals: no articulated object")
    successes = {o: len(point_index_by_object.get(o, ())) for o in objects}
    alloc = allocate_proposals(successes, int(num_proposals), params.object_smoothing,
                               params.min_proposals_per_object)
    rows: list[dict] = []
    for oid in objects:
        k = alloc[oid]
        if k == 0:
            continue
        cloud = clouds[oid]
        counts = point_counts(np.asarray(point_index_by_object.get(oid, []), np.int64), len(cloud.on_part), oid)
        mask = handle_candidates(cloud, interactables[oid]["handle_pos_obj_m"], params.handle_radius_m)
        p = inverse_frequency_probabilities(counts, params.point_smoothing, mask)
        for i in rng.choice(len(p), size=k, replace=True, p=p):
            rows.append({"object_id": oid, "point_index": int(i), "point_count": int(counts[i]),
                         "point_probability": float(p[i]), "object_successes": successes[oid],
                         "object_proposals": int(k), "proposal_id": len(rows)})
    return rows
