"""Exports of a release into other dataset layouts (docs/export.md).

- :mod:`dexdata.export.lerobot`: ``export_lerobot``, one LeRobot dataset (LeRobotDataset v3.0
  layout) per hand of a release.
"""

from dexdata.export.lerobot import ExportError, export_lerobot  # noqa: F401
