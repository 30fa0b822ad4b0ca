"""Names of a package loaded on first access (PEP 562): a package whose heavy modules (torch,
warp, an engine) a light import such as a Snakemake start should not pay for lists each name with
its module and gets the module-level ``__getattr__`` / ``__dir__`` from :func:`lazy_names`."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_names(package: str, names: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for the package ``package`` whose module globals are ``namespace``:
    a name of ``names`` (name -> the module that defines it) is imported on its first access and
    then kept in ``namespace``; any other name is an AttributeError naming the package."""

    def __getattr__(name: str):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *names})

    return __getattr__, __dir__
