"""Deterministic seeds: every random choice derives its seed from (global seed, stage, item).

No module-level RNG exists anywhere in dexdata: functions take a ``numpy.random.Generator`` (or a
seed) built here and passed in explicitly.
"""

from __future__ import annotations

import hashlib

import numpy as np


def derive_seed(seed: int, stage: str, *items: object) -> int:
    """Return a 63-bit seed from the global seed, a stage name and any item keys.

    The value depends only on the arguments' text (blake2b), never on Python's hash
    randomisation, so it is the same on every run and platform.
    """
    text = "\x1f".join([str(int(seed)), stage, *[str(i) for i in items]])
    digest = hashlib.blake2b(text.encode("utf-8"), digest_size=8).digest()
    return int.from_bytes(digest, "little") & ((1 << 63) - 1)


def make_rng(seed: int, stage: str, *items: object) -> np.random.Generator:
    """A numpy Generator seeded with :func:`derive_seed`."""
    return np.random.default_rng(derive_seed(seed, stage, *items))
