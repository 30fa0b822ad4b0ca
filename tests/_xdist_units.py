"""How the suite is split over pytest-xdist's workers (``-n auto --dist loadgroup``, pyproject's
addopts; docs/decisions.md "A faster `.ci/run`").

A *unit* is what one worker runs from start to end: a test file, or every file that takes one of
the session's shared builds (``smoke_build``, ``lift_release``, ...: session fixtures that build
something expensive, which a worker would otherwise build again for itself), joined with every
other file that shares a build with them. So a module fixture is built once (its file is one
unit), a session build once (its users are one unit), as in a serial run. Each item is marked
``xdist_group(<unit>)``; xdist's loadgroup scheduler hands out whole groups, in the order of the
items, a worker taking the next group when it has two tests or fewer left.

:func:`assign_units` also puts the units of ``first`` (the longest, measured: docs/benchmarks.md)
at the front, so the longest runs from the start instead of being left for last while the other
worker idles. Outside xdist (``-n 0``) nothing is marked and the order is the collection's.

:func:`run_shared_dir`: a folder the run's workers share (under the controller's base temp folder,
new each run): the one warp kernel cache of the run's builds (``dag_kernel_cache``).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path

import pytest


def _file_of(item: pytest.Item) -> str:
    return item.nodeid.split("::", 1)[0]


def units_of(items: Sequence[pytest.Item], shared: Collection[str]) -> dict[str, str]:
    """file (its node id) -> unit name: ``shared:<build>+<build>`` for the files joined by the
    ``shared`` session fixtures they take (directly or through other fixtures), else the file."""
    parent: dict[str, str] = {}

    def root(f: str) -> str:
        while parent[f] != f:
            parent[f] = parent[parent[f]]
            f = parent[f]
        return f

    user_of: dict[str, str] = {}  # shared fixture -> the first file that takes it
    builds_of: dict[str, set[str]] = {}
    for item in items:
        f = _file_of(item)
        parent.setdefault(f, f)
        for name in sorted(set(getattr(item, "fixturenames", ())) & set(shared)):
            builds_of.setdefault(f, set()).add(name)
            first = user_of.setdefault(name, f)
            a, b = root(first), root(f)
            if a != b:
                parent[b] = a
    names: dict[str, set[str]] = {}
    for f, builds in builds_of.items():
        names.setdefault(root(f), set()).update(builds)
    return {f: f"shared:{'+'.join(sorted(names[root(f)]))}" if root(f) in names else f for f in parent}


def assign_units(items: list[pytest.Item], shared: Collection[str], first: Sequence[str]) -> None:
    """Mark each item ``xdist_group(<its unit>)`` and reorder ``items`` in place: the units holding
    a file of ``first`` in that order, then the others in collection order; a unit's items stay
    together, in their collection order."""
    unit = units_of(items, shared)
    rank_of_file = {f: i for i, f in enumerate(first)}
    rank: dict[str, int] = {}
    appearance: dict[str, int] = {}
    for item in items:
        u = unit[_file_of(item)]
        appearance.setdefault(u, len(appearance))
        rank[u] = min(rank.get(u, len(first)), rank_of_file.get(_file_of(item), len(first)))
    for item in items:
        item.add_marker(pytest.mark.xdist_group(unit[_file_of(item)]))
    order = {id(item): i for i, item in enumerate(items)}
    items.sort(key=lambda it: (rank[unit[_file_of(it)]], appearance[unit[_file_of(it)]], order[id(it)]))


def distributed(config: pytest.Config) -> bool:
    """Whether this process is an xdist worker of a ``--dist loadgroup`` run (units apply): xdist sets
    a worker's ``loadgroup`` option from the run's ``--dist`` (its own ``dist`` is "no")."""
    return hasattr(config, "workerinput") and bool(getattr(config.option, "loadgroup", False))


def run_shared_dir(config: pytest.Config, tmp_path_factory: pytest.TempPathFactory, name: str) -> Path:
    """``name`` under the run's base temp folder, shared by its xdist workers (each worker's own base
    temp folder is ``<run's>/popen-gw<N>``); outside xdist the session's own new folder."""
    if not hasattr(config, "workerinput"):
        return tmp_path_factory.mktemp(name)
    d = tmp_path_factory.getbasetemp().parent / name
    d.mkdir(exist_ok=True)
    return d


def auto_workers(cores: int, cap: int) -> int:
    """``-n auto``'s workers on ``cores`` usable cores: one per core, at most ``cap``; 0 (no worker
    processes: the tests run in this one) on a single core."""
    if cores < 1 or cap < 1:
        raise ValueError(f"cores and cap must be positive, got cores={cores}, cap={cap}")
    return 0 if cores == 1 else min(cores, cap)
