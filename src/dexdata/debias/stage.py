"""The debias step as files in, files out (``python -m dexdata.debias conditions``): a round's
successes -> the next round's proposal conditions (Parquet) with the point counts, the associated
points and a summary JSON. The in-memory API is :mod:`dexdata.debias.conditions`.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import pyarrow as pa
import pyarrow.parquet as pq

from dexdata.debias.associate import HandHeading, associate_grasps
from dexdata.debias.conditions import (
    DebiasParams, conditions_from_counts, conditions_summary, read_grasp_tables, select_successes,
    success_point_counts,
)
from dexdata.debias.objects import PointClouds, scene_rows
from dexdata.io import write_json, write_parquet
from dexdata.seeding import make_rng

log = logging.getLogger(__name__)


def run_debias(success_paths: Sequence[str | Path], object_dirs: Sequence[str | Path], hand_dir: str | Path,
               num_proposals: int, seed: int, round_index: int, grasp_cfg: dict[str, Any],
               debias_cfg: dict[str, Any] | None, out_conditions: str | Path,
               out_counts: str | Path | None = None, out_associated: str | Path | None = None,
               summary_path: str | Path | None = None, label_paths: Sequence[str | Path] = ()) -> dict[str, Any]:
    """Files in, files out, for a rule: reads the successes, writes the conditions (and optionally
    the point counts and the associated points) as Parquet, and a summary JSON.

    ``success_paths``: grasp tables; when ``label_paths`` (simulate tables) are given, only the
    grasps labelled successful count. ``grasp_cfg``: the seed stage's ``grasp`` block (its
    ``scales``, ``scene``, ``poses_per_scale``). The generator is
    ``make_rng(seed, "debias", hand, round_index)``.
    """
    params = DebiasParams.from_config(debias_cfg)
    hand = HandHeading.load(hand_dir)
    grasps = read_grasp_tables(success_paths)
    if label_paths:
        grasps = select_successes(grasps, pa.concat_tables([pq.read_table(p) for p in label_paths],
                                                           promote_options="permissive"))
    clouds = PointClouds(object_dirs)
    associated = associate_grasps(grasps, clouds, hand, params.near_side_band_m, where="successes")
    counts = success_point_counts(grasps, clouds, hand, params, associated)
    scenes = scene_rows(list(clouds.dirs.values()), list(grasp_cfg["scales"]), grasp_cfg.get("scene", "table"),
                        int(grasp_cfg.get("poses_per_scale", 1)))
    rng = make_rng(seed, "debias", hand.name, int(round_index))
    table = conditions_from_counts(counts, scenes, hand.name, int(num_proposals), rng, clouds, params)
    write_parquet(out_conditions, table)
    if out_counts is not None:
        write_parquet(out_counts, counts)
    if out_associated is not None:
        write_parquet(out_associated, associated)
    summary = conditions_summary(table, counts)
    summary.update(hand=hand.name, round=int(round_index), successes=int(grasps.num_rows), params=params.as_dict())
    if summary_path is not None:
        write_json(summary_path, summary)
    log.info("%s round %d: %d proposals over %d objects from %d successes", hand.name, round_index,
             table.num_rows, summary["objects_with_proposals"], grasps.num_rows)
    return summary
