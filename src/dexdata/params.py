"""Typed parameters from configuration blocks, and config paths: the two helpers every stage uses
to read its slice of the config. Nothing here knows the config's layout (that is
:mod:`dexdata.config`, which sits above the stages it validates).
"""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def from_config(cls, cfg: dict):
    """An instance of the dataclass ``cls`` from the config keys that name its fields."""
    return cls(**{k: cfg[k] for k in cls.__dataclass_fields__ if k in cfg})


def resolve_path(path: str | Path, base_dir: Path = REPO_ROOT) -> Path:
    """An absolute path for a config path: absolute as is, else relative to ``base_dir``."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (base_dir / p)
