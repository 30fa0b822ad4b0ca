"""The rebalance cap of a round's merge (lift per item, articulation per object): :func:`capped`."""

from __future__ import annotations

from collections import Counter
from typing import Sequence

import numpy as np
import pyarrow as pa


def capped(new_rows: list[dict], previous: pa.Table, keys: Sequence[str], cap: int | None,
           rng: np.random.Generator) -> list[dict]:
    """New rows with every group (the values of ``keys``) capped at ``cap`` rows in total, earlier
    rows (``previous``) counted and never dropped; a group over the cap keeps a seeded random subset
    of its new rows (in input order). ``cap`` None: every row."""
    if cap is None:
        return new_rows
    have = Counter(zip(*(previous.column(k).to_pylist() for k in keys)))
    by_group: dict[tuple, list[int]] = {}
    for i, r in enumerate(new_rows):
        by_group.setdefault(tuple(r[k] for k in keys), []).append(i)
    keep: list[int] = []
    for group in sorted(by_group):
        idx = by_group[group]
        room = max(0, int(cap) - have[group])
        if len(idx) > room:
            idx = sorted(rng.choice(idx, size=room, replace=False).tolist())
        keep += idx
    return [new_rows[i] for i in sorted(keep)]
