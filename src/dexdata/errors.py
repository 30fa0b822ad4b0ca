"""Exception types shared by every stage.

Every error that comes from user input names the offending file (or config key) and the reason,
so that a message can be read without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class DexdataError(Exception):
    """Base class of every error dexdata raises on purpose."""


class ConfigError(DexdataError):
    """The configuration is invalid; raised before any job runs."""


class ReleaseError(DexdataError):
    """A release cannot be written or read (names the folder or file and the reason)."""


class AssetError(DexdataError):
    """An asset (object mesh, hand description) cannot be used.

    Attributes:
        path: the file the problem is in (or None for procedural assets).
        stage: the processing step that found it (``load``, ``repair``, ...).
        reason: a short human-readable reason.
    """

    def __init__(self, path: str | Path | None, stage: str, reason: str):
        self.path = None if path is None else str(path)
        self.stage = stage
        self.reason = reason
        where = self.path if self.path is not None else "<procedural>"
        super().__init__(f"{where}: {stage}: {reason}")


class DescriptionError(AssetError, ValueError):
    """A robot description file (URDF or MJCF of a hand or of an articulated object) is malformed or
    inconsistent. The one error type of :mod:`dexdata.urdf` and :mod:`dexdata.hands.mjcf`; also a
    ValueError, so callers that treat bad input as a value error keep working."""

    def __init__(self, path: str | Path | None, reason: str):
        super().__init__(path, "description", reason)


# The hands' name for the same error (hand descriptions are robot descriptions).
HandDescriptionError = DescriptionError
