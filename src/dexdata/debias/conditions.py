"""The debias stage's one-call API: from a round's successes to the next round's proposal conditions.

:func:`debias_conditions` (in memory) and :func:`dexdata.debias.stage.run_debias` (files in, files out; what a rule
calls) do, for one hand:

1. the associated point of every success (:func:`dexdata.debias.associate.associate_grasps`);
2. per object, the count of each point as an associated point (:data:`schema.POINT_COUNTS`);
3. the scenes (object, scale, stable pose) proposals can be placed in, as the seed stage picks them;
4. per object, the number of proposals (:func:`dexdata.debias.frequency.allocate_proposals`, more
   for objects with fewer successes) over the objects that have a scene;
5. per proposal, a scene (the object's scenes in an ``rng``-shuffled order, round robin) and a
   condition point drawn with probability inversely proportional to its count
   (:func:`dexdata.debias.frequency.sample_condition_points`) among the points of that scene that
   a hand can reach: in table-top scenes, points at least ``min_point_height_m`` above the table
   top (all points when none is).

Everything random comes from the one ``numpy.random.Generator`` passed in, consumed in a fixed
order (objects by id, then scenes), so the same inputs and seed give the same table.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.debias import schema
from dexdata.debias.associate import HandHeading, associate_grasps, point_indices_by_object, quat_wxyz_to_matrix
from dexdata.debias.frequency import (
    OBJECT_SMOOTHING, POINT_SMOOTHING, MIN_PROPOSALS_PER_OBJECT, allocate_proposals, counts_by_object,
    inverse_frequency_probabilities, point_counts_table,
)
from dexdata.debias.objects import PointClouds, scene_rows
from dexdata.errors import ConfigError, DexdataError

log = logging.getLogger(__name__)

GRASP_KEYS = ("object_id", "scale_m", "pose_id", "hand", "grasp_id")
MIN_POINT_HEIGHT_M = 0.02


@dataclass(frozen=True)
class DebiasParams:
    """Parameters of the debias step (a ``debias`` config block; every key optional).

    point_smoothing: pseudo-count c0 of the point weights 1 / (count + c0), > 0.
    object_smoothing: pseudo-count of the object weights 1 / (successes + s0), > 0.
    min_proposals_per_object: floor of the allocation (lowered when the total is too small).
    min_point_height_m: table-top scenes: condition points must be at least this far above the
        table top (z world) to count as reachable; 0 keeps every point.
    near_side_band_m: the associated-point tie band (None: the cloud's median point spacing).
    """
    point_smoothing: float = POINT_SMOOTHING
    object_smoothing: float = OBJECT_SMOOTHING
    min_proposals_per_object: int = MIN_PROPOSALS_PER_OBJECT
    min_point_height_m: float = MIN_POINT_HEIGHT_M
    near_side_band_m: float | None = None

    def __post_init__(self):
        for key in ("point_smoothing", "object_smoothing"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                raise ConfigError(f"debias.{key}: expected a positive number, got {v!r}")
        m = self.min_proposals_per_object
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0:
            raise ConfigError(f"debias.min_proposals_per_object: expected an integer >= 0, got {m!r}")
        h = self.min_point_height_m
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not np.isfinite(h) or h < 0:
            raise ConfigError(f"debias.min_point_height_m: expected a number >= 0, got {h!r}")
        b = self.near_side_band_m
        if b is not None and (isinstance(b, bool) or not isinstance(b, (int, float)) or not np.isfinite(b) or b < 0):
            raise ConfigError(f"debias.near_side_band_m: expected null or a number >= 0, got {b!r}")

    @staticmethod
    def from_config(cfg: dict[str, Any] | None) -> "DebiasParams":
        """From a config block; unknown keys are a ConfigError naming them."""
        cfg = dict(cfg or {})
        unknown = sorted(set(cfg) - set(DebiasParams.__dataclass_fields__))
        if unknown:
            raise ConfigError(f"debias: unknown keys {unknown} (known: {sorted(DebiasParams.__dataclass_fields__)})")
        return DebiasParams(**cfg)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# -- inputs -------------------------------------------------------------------------------------
def read_grasp_tables(paths: Sequence[str | Path]) -> pa.Table:
    """Concatenate grasp tables (Parquet) of one schema; the first file's metadata is kept.

    Raises DexdataError naming the file that is missing, unreadable or whose
    columns differ from the first.
    """
    tables = []
    for p in map(Path, paths):
        if not p.is_file():
            raise DexdataError(f"{p}: grasp table not found")
        try:
            t = pq.read_table(p)
        except Exception as e:  # noqa: BLE001 - pyarrow raises several types
            raise DexdataError(f"{p}: not a readable Parquet file ({e})") from None
        if tables and t.schema.names != tables[0].schema.names:
            raise DexdataError(f"{p}: columns {t.schema.names} differ from {paths[0]}'s {tables[0].schema.names}")
        if tables and (t.schema.metadata or {}).get(b"dexdata.joint_names") != \
                (tables[0].schema.metadata or {}).get(b"dexdata.joint_names"):
            raise DexdataError(f"{p}: joint names differ from {paths[0]}'s")
        tables.append(t)
    if not tables:
        raise DexdataError("no grasp tables given")
    meta = tables[0].schema.metadata
    out = pa.concat_tables([t.replace_schema_metadata(meta).cast(tables[0].schema) for t in tables])
    return out.replace_schema_metadata(meta)


def select_successes(grasps: pa.Table, labels: pa.Table, column: str = "success") -> pa.Table:
    """The rows of ``grasps`` whose simulator label (``labels``, e.g. ``simulate/<hand>/<shard>``)
    is true, matched on (object_id, scale_m, pose_id, hand, grasp_id); grasp order and metadata
    kept. A grasp without a label is not a success."""
    missing = [c for c in (*GRASP_KEYS, column) if c not in labels.schema.names]
    if missing:
        raise DexdataError(f"label table lacks the column(s) {missing}")
    missing = [c for c in GRASP_KEYS if c not in grasps.schema.names]
    if missing:
        raise DexdataError(f"grasp table lacks the column(s) {missing}")

    def keys(t: pa.Table) -> list[tuple]:
        cols = [t.column(c).to_pylist() for c in GRASP_KEYS]
        cols[1] = [round(float(v), 9) for v in cols[1]]
        return list(zip(*cols))

    ok = {k for k, s in zip(keys(labels), labels.column(column).to_pylist()) if s}
    mask = pa.array([k in ok for k in keys(grasps)], pa.bool_())
    return grasps.filter(mask)


# -- conditions ---------------------------------------------------------------------------------
def reachable_points(points_world_m: np.ndarray, scene: str, min_point_height_m: float) -> np.ndarray:
    """(N,) mask of condition-point candidates: above ``min_point_height_m`` (table scenes)."""
    if scene != "table" or min_point_height_m <= 0:
        return np.ones(len(points_world_m), bool)
    return points_world_m[:, 2] >= float(min_point_height_m)


def conditions_from_counts(counts: pa.Table, scenes: Sequence[dict], hand: str, num_proposals: int,
                           rng: np.random.Generator, clouds: PointClouds,
                           params: DebiasParams = DebiasParams()) -> pa.Table:
    """Steps 4 and 5 of the module doc: the conditions table (:func:`schema.conditions_schema`).

    Args:
        counts: :data:`schema.POINT_COUNTS` rows; objects with a scene but no row count as 0
            successes with all-zero counts.
        scenes: :data:`schema.SCENES` rows (:func:`dexdata.debias.objects.scene_rows`).
        hand: the hand name written to every row.
        num_proposals: total proposals (rows), split over the objects that have a scene.
        rng: the only source of randomness.
        clouds: the objects' point clouds.
    """
    by_object: dict[str, list[dict]] = {}
    for s in scenes:
        by_object.setdefault(s["object_id"], []).append(s)
    per_point = counts_by_object(counts)
    successes = dict(zip(counts.column("object_id").to_pylist(), counts.column("num_successes").to_pylist()))
    if num_proposals and not by_object:
        raise DexdataError(f"cannot place {num_proposals} proposals: no object has a scene (accepted object with "
                           "a stable pose at a configured scale)")
    alloc = allocate_proposals({o: int(successes.get(o, 0)) for o in by_object}, num_proposals,
                               params.object_smoothing, params.min_proposals_per_object)
    cols: dict[str, list] = {f.name: [] for f in schema.CONDITION_FIELDS}
    for oid in sorted(by_object):
        k = alloc[oid]
        if k == 0:
            continue
        unit = clouds.unit(oid, "scenes")
        c = per_point.get(oid, np.zeros(len(unit), np.int64))
        if len(c) != len(unit):
            raise DexdataError(f"object {oid!r}: point counts have {len(c)} entries, its point cloud "
                               f"{clouds.dirs[oid]} has {len(unit)} points")
        obj_scenes = sorted(by_object[oid], key=lambda s: (float(s["scale_m"]), int(s["pose_id"])))
        order = rng.permutation(len(obj_scenes))
        per_scene = np.bincount(order[np.arange(k) % len(obj_scenes)], minlength=len(obj_scenes))
        for si, sc in enumerate(obj_scenes):
            n = int(per_scene[si])
            if n == 0:
                continue
            scale = float(sc["scale_m"])
            rot = quat_wxyz_to_matrix(np.asarray(sc["object_quat_wxyz_world"], np.float64))[0]
            pos = np.asarray(sc["object_pos_world_m"], np.float64)
            pts_obj = unit[:, :3] * scale
            pts_world = pts_obj @ rot.T + pos
            mask = reachable_points(pts_world, sc["scene"], params.min_point_height_m)
            p = inverse_frequency_probabilities(c, params.point_smoothing, mask)
            idx = rng.choice(len(p), size=n, replace=True, p=p)
            for i in idx:
                cols["object_id"].append(oid)
                cols["scale_m"].append(scale)
                cols["pose_id"].append(int(sc["pose_id"]))
                cols["scene"].append(sc["scene"])
                cols["hand"].append(hand)
                cols["object_pos_world_m"].append(pos.tolist())
                cols["object_quat_wxyz_world"].append([float(v) for v in sc["object_quat_wxyz_world"]])
                cols["point_index"].append(int(i))
                cols["point_obj_m"].append(pts_obj[i].tolist())
                cols["point_world_m"].append(pts_world[i].tolist())
                cols["point_count"].append(int(c[i]))
                cols["point_probability"].append(float(p[i]))
                cols["object_successes"].append(int(successes.get(oid, 0)))
                cols["object_proposals"].append(int(k))
    cols["proposal_id"] = list(range(len(cols["object_id"])))
    return schema.to_table(cols, schema.conditions_schema(params.as_dict()))


def debias_conditions(successes: pa.Table, object_dirs: Sequence[str | Path], hand: HandHeading | str | Path,
                      num_proposals: int, rng: np.random.Generator, scales_m: Sequence[float],
                      scene: str = "table", poses_per_scale: int = 1,
                      params: DebiasParams = DebiasParams()) -> pa.Table:
    """Conditions of ``num_proposals`` new proposals of one hand (the module doc's five steps).

    Args:
        successes: the current dataset's successful grasps of this hand (grasp-table columns,
            :mod:`dexdata.grasp.schema`; world frame).
        object_dirs: ``assets/objects/<id>`` folders of every object proposals may go to (objects
            without successes included: they are the ones that need proposals most).
        hand: a :class:`HandHeading` or the hand's ``assets/hands/<hand>`` folder.
        num_proposals: rows of the result.
        rng: seeded generator (e.g. ``dexdata.seeding.make_rng(seed, "debias", hand, round)``).
        scales_m, scene, poses_per_scale: the scenes, as the seed stage's ``grasp`` config block.
        params: :class:`DebiasParams`.

    Returns a :func:`schema.conditions_schema` table, ``num_proposals`` rows, ordered by object id.
    """
    heading = hand if isinstance(hand, HandHeading) else HandHeading.load(hand)
    clouds = PointClouds(object_dirs)
    counts = success_point_counts(successes, clouds, heading, params)
    scenes = scene_rows(list(clouds.dirs.values()), scales_m, scene, poses_per_scale)
    return conditions_from_counts(counts, scenes, heading.name, num_proposals, rng, clouds, params)


def success_point_counts(successes: pa.Table, clouds: PointClouds, hand: HandHeading,
                         params: DebiasParams = DebiasParams(), associated: pa.Table | None = None) -> pa.Table:
    """Steps 1 and 2: :data:`schema.POINT_COUNTS` over every object of ``clouds``."""
    if associated is None:
        associated = associate_grasps(successes, clouds, hand, params.near_side_band_m, where="successes")
    indices = point_indices_by_object(associated)
    return point_counts_table(indices, {o: clouds.num_points(o) for o in clouds.object_ids})


def conditions_summary(conditions: pa.Table, counts: pa.Table) -> dict[str, Any]:
    """Numbers worth logging: proposals per object, share of never-seen condition points."""
    per_obj: dict[str, int] = {}
    for o in conditions.column("object_id").to_pylist():
        per_obj[o] = per_obj.get(o, 0) + 1
    pc = np.asarray(conditions.column("point_count").to_pylist(), np.int64)
    return {
        "proposals": int(conditions.num_rows),
        "objects": int(counts.num_rows),
        "objects_with_proposals": len(per_obj),
        "proposals_per_object": dict(sorted(per_obj.items())),
        "share_unseen_condition_points": float((pc == 0).mean()) if len(pc) else 0.0,
        "points_associated_per_object": dict(zip(counts.column("object_id").to_pylist(),
                                                 counts.column("num_points_associated").to_pylist())),
    }
