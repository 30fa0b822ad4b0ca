"""Every test under tests/dag runs the real Snakemake workflow: marked ``dag``."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "tests/dag/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.dag)
