"""Combine the per-shard seed summaries into one per-hand summary (counts, times, metric means)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from dexdata.io import read_json, write_json

# per-shard metric means combined as grasp-weighted means (entropies are per shard, not pooled)
METRIC_MEANS = ("sr_all6", "sr_any", "q1_mean", "pen_mean_mm")


def combine_summaries(paths: list[str | Path], out: str | Path) -> dict[str, Any]:
    """Sum counts and times per hand over shard summaries; write ``out`` (JSON)."""
    per_hand: dict[str, dict[str, Any]] = defaultdict(lambda: {"shards": 0, "items": 0, "started": 0, "kept": 0,
                                                               "non_finite": 0, "seconds_optimise": 0.0})
    weighted: dict[str, dict[str, list[tuple[float, int]]]] = defaultdict(lambda: defaultdict(list))
    for p in paths:
        s = read_json(p)
        h = per_hand[s["hand"]]
        m = (s.get("metrics") or {}).get("hands", {}).get(s["hand"])
        if m:
            for key in METRIC_MEANS:
                if m.get(key) is not None:
                    weighted[s["hand"]][key].append((float(m[key]), int(m["num_grasps"])))
        h["shards"] += 1
        for k in ("items", "started", "kept", "non_finite"):
            h[k] += int(s.get(k, 0))
        h["seconds_optimise"] += float(s.get("seconds_optimise", 0.0))
        h["num_spheres"] = s.get("num_spheres")
        h["steps"] = s.get("steps")
    result = {}
    for hand, v in sorted(per_hand.items()):
        means = {}
        for key, pairs in weighted[hand].items():
            n = sum(w for _, w in pairs)
            means[key] = sum(x * w for x, w in pairs) / n if n else None
        result[hand] = {**v, "kept_fraction": v["kept"] / v["started"] if v["started"] else 0.0, **means}
    write_json(out, result)
    return result
