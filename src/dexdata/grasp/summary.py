"""Combine the per-shard seed summaries into one per-hand summary."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from dexdata.io import read_json, write_json


def combine_summaries(paths: list[str | Path], out: str | Path) -> dict[str, Any]:
    """Sum counts and times per hand over shard summaries; write ``out`` (JSON)."""
    per_hand: dict[str, dict[str, Any]] = defaultdict(lambda: {"shards": 0, "items": 0, "started": 0, "kept": 0,
                                                               "non_finite": 0, "seconds_optimise": 0.0})
    for p in paths:
        s = read_json(p)
        h = per_hand[s["hand"]]
        h["shards"] += 1
        for k in ("items", "started", "kept", "non_finite"):
            h[k] += int(s.get(k, 0))
        h["seconds_optimise"] += float(s.get("seconds_optimise", 0.0))
        h["num_spheres"] = s.get("num_spheres")
        h["steps"] = s.get("steps")
    result = {hand: {**v, "kept_fraction": v["kept"] / v["started"] if v["started"] else 0.0}
              for hand, v in sorted(per_hand.items())}
    write_json(out, result)
    return result
