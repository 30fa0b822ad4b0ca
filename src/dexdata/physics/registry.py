"""The physics backend registry: names -> backend classes, engines imported on first use.

``get_backend("sapien")`` imports :mod:`dexdata.physics.sapien` (which registers its class with
:func:`register_backend`) only when it is first asked for, so importing :mod:`dexdata.physics`
imports no engine. A backend shipped elsewhere registers itself with the decorator, or is listed
in :data:`ENGINE_MODULES` (name -> the module whose import registers it).
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any, Callable, Mapping, Sequence, TypeVar

DEFAULT_BACKEND = "sapien"
ENGINE_MODULES: dict[str, str] = {  # backends of this package, imported lazily by get_backend
    "sapien": "dexdata.physics.sapien",
    "mujoco": "dexdata.physics.mujoco",
    "mjwarp": "dexdata.physics.mjwarp",
}
# the engines built on MuJoCo's model (one model builder, dexdata.physics.mujoco.model): both take
# MuJoCo's contact and stepping constants, config simulate.mujoco, as their `mujoco` option
MUJOCO_ENGINES = ("mujoco", "mjwarp")
_registry: dict[str, type] = {}

T = TypeVar("T", bound=type)


def register_backend(name: str) -> Callable[[T], T]:
    """Class decorator: register a :class:`dexdata.physics.backend.PhysicsBackend` under ``name``
    (sets its ``name`` attribute). A name that is already taken by another class keeps its entry
    and warns (as ManiSkill's agent registry does)."""

    def decorate(cls: T) -> T:
        old = _registry.get(name)
        if old is not None and old is not cls:
            warnings.warn(f"physics backend {name!r} is already registered ({old.__module__}.{old.__qualname__}); "
                          f"{cls.__module__}.{cls.__qualname__} is not registered", stacklevel=2)
            return cls
        cls.name = name
        _registry[name] = cls
        return cls

    return decorate


def available_backends() -> tuple[str, ...]:
    """Every backend name :func:`get_backend` accepts (sorted), registered or importable."""
    return tuple(sorted(set(ENGINE_MODULES) | set(_registry)))


def get_backend(name: str = DEFAULT_BACKEND, **options):
    """A new instance of the backend registered as ``name`` (its engine imported on first use),
    made with ``options`` (the class's keyword arguments, e.g. ``workers`` of the mujoco backend).

    Raises:
        ValueError: ``name`` is not a known backend (the message lists the known ones).
    """
    if name not in _registry:
        module = ENGINE_MODULES.get(name)
        if module is None:
            raise ValueError(f"unknown physics backend {name!r}; known backends: {', '.join(available_backends())}")
        importlib.import_module(module)
        if name not in _registry:
            raise ValueError(f"physics backend {name!r}: importing {module} registered no backend of that name")
    return _registry[name](**options)


def make_backend(name: str = DEFAULT_BACKEND, engine_options: Mapping[str, Mapping[str, Any]] | None = None):
    """:func:`get_backend` of ``name`` with its entry of ``engine_options`` (engine name -> the
    backend's keyword arguments, :func:`engine_options`; an engine without an entry: defaults).

    Raises:
        ValueError: ``engine_options`` names an unknown engine.
    """
    engine_options = engine_options or {}
    unknown = sorted(set(engine_options) - set(available_backends()))
    if unknown:
        raise ValueError(f"engine options for unknown physics backends {unknown}; known: {', '.join(available_backends())}")
    return get_backend(name, **dict(engine_options.get(name) or {}))


def engine_options(engines: Sequence[str], mujoco: Mapping[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """The backend options of the config for the engines of ``engines`` (:func:`engines_of`) that
    take any: ``mujoco`` (config ``simulate.mujoco``, MujocoParams fields) for the MuJoCo engines
    (:data:`MUJOCO_ENGINES`). Engines not in use get no entry, so a job that runs none of them
    does not depend on those values (its params, and so its reruns, stay the same)."""
    return {e: {"mujoco": dict(mujoco or {})} for e in dict.fromkeys(engines) if e in MUJOCO_ENGINES}


def engines_of(backend: str = DEFAULT_BACKEND, require: Sequence[str] = ()) -> tuple[str, ...]:
    """The engines that label every lift and articulation trajectory (config ``simulate.backend``,
    ``simulate.require``): ``backend``, the primary, first, then the others of ``require`` in their
    order, each once."""
    return tuple(dict.fromkeys([backend, *require]))


def deciding_engines(backend: str = DEFAULT_BACKEND, require: Sequence[str] = ()) -> tuple[str, ...]:
    """The engines whose verdicts decide a trajectory's ``success`` (all must say success): every
    engine of ``require`` (each once), or the primary ``backend`` alone when ``require`` is empty."""
    return tuple(dict.fromkeys(require)) or (backend,)
