"""Hand descriptions checked before any job: the reading ``hand_model`` does, plus physical checks.

:func:`check_hand` reads a hand exactly as the ``hand_model`` job does (:func:`~dexdata.hands.registry.
load_hand`: the URDF reader :func:`dexdata.urdf.read_urdf` or :func:`~dexdata.hands.mjcf.parse_mjcf`,
meshes resolved, the tree cut at ``root_link``, actuated / mimic / locked joints applied), so a
description the job would reject is rejected at ``dexdata config check`` and at the Snakefile's start.
The reader stops at its first problem (a joint loop, a missing parent link, a missing mesh, inverted
limits, a non-finite origin or axis, several roots); on a description it reads, :func:`physical_problems`
then lists every physical problem of the model:

- a link's mass is negative, or 0 with a nonzero inertia;
- a link with mass has an inertia tensor that is not positive definite (zero inertia included);
- joint limits out of order, non-finite origins, axes and centres of mass (the readers check them too).

Links with neither mass nor inertia are frames (fingertip frames, a forearm stub): ``sim.urdf`` gives
them ``sim_urdf.DEFAULT_MASS_KG`` and a small inertia, and ``model.json`` lists them
(``massless_links``). A tensor whose principal moments violate the triangle inequality
(I1 + I2 >= I3, which a real body satisfies) is a warning, not an error: ManiSkill's Ability and
Allegro URDFs have such links and simulate as they are.

Every message names the file, the element (``link 'x'``, ``joint 'y'``) and the reason. Parsing only
(no mesh is loaded, no sphere fitted): a few tens of milliseconds per hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from dexdata.errors import ConfigError, DescriptionError
from dexdata.hands.model import HandModel
from dexdata.hands.registry import HandSpec, load_hand

# the relative tolerance of the triangle inequality of principal moments
TRIANGLE_RTOL = 1e-6


@dataclass
class HandCheck:
    """What :func:`check_hand` found: ``errors`` (the hand cannot be built) and ``warnings``, each a
    ``<file>: <element>: <reason>`` line; the model when the description could be read."""

    name: str
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    model: HandModel | None = None

    @property
    def ok(self) -> bool:
        return not self.errors


def inertia_tensor(inertia_link) -> np.ndarray:
    """(3, 3) from ``(ixx, iyy, izz, ixy, ixz, iyz)``."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia_link)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def massless_links(model: HandModel) -> list[str]:
    """The frame links: no mass and no inertia (``sim.urdf`` gives them a small default)."""
    return [n for n, link in model.links.items()
            if link.mass_kg == 0.0 and not np.any(inertia_tensor(link.inertia_link))]


def physical_problems(model: HandModel) -> tuple[list[str], list[str]]:
    """(errors, warnings) of a model's masses, inertias, joint limits, origins and axes (module
    docstring), each ``<file>: <element>: <reason>``."""
    path = model.source_path
    errors: list[str] = []
    warnings: list[str] = []
    for name, link in model.links.items():
        what = f"{path}: link {name!r}"
        tensor = inertia_tensor(link.inertia_link)
        if not np.isfinite(link.mass_kg) or not np.all(np.isfinite(tensor)) or not np.all(np.isfinite(link.com_link)):
            errors.append(f"{what}: non-finite mass, inertia or centre of mass")
            continue
        if link.mass_kg < 0.0:
            errors.append(f"{what}: negative mass {link.mass_kg} kg")
            continue
        if link.mass_kg == 0.0:
            if np.any(tensor):
                errors.append(f"{what}: mass 0 with a nonzero inertia")
            continue
        moments = np.linalg.eigvalsh(tensor)
        if not np.any(tensor):
            errors.append(f"{what}: zero inertia (mass {link.mass_kg} kg)")
        elif moments.min() <= 0.0:
            errors.append(f"{what}: inertia is not positive definite (principal moments "
                          f"{', '.join(f'{m:.3g}' for m in moments)} kg m^2)")
        elif moments[0] + moments[1] < moments[2] * (1.0 - TRIANGLE_RTOL):
            warnings.append(f"{what}: principal moments {', '.join(f'{m:.3g}' for m in moments)} kg m^2 "
                            "violate the triangle inequality (I1 + I2 >= I3)")
    for j in model.joints:
        what = f"{path}: joint {j.name!r}"
        if not np.all(np.isfinite(j.origin_parent)):
            errors.append(f"{what}: non-finite origin")
        if j.kind == "fixed":
            continue
        axis = np.asarray(j.axis_child, dtype=np.float64)
        if not np.all(np.isfinite(axis)) or abs(float(np.linalg.norm(axis)) - 1.0) > 1e-6:
            errors.append(f"{what}: axis {axis.tolist()} is not a finite unit vector")
        if not (np.isfinite(j.lower) and np.isfinite(j.upper)):
            errors.append(f"{what}: non-finite limits [{j.lower}, {j.upper}]")
        elif j.lower > j.upper:
            errors.append(f"{what}: limit lower {j.lower} > upper {j.upper}")
    return errors, warnings


def check_hand(spec: HandSpec) -> HandCheck:
    """Read the hand as ``hand_model`` does and check it (module docstring); never raises on a bad
    description: the problems are in the result."""
    out = HandCheck(spec.name)
    try:
        model = load_hand(spec)
    except DescriptionError as e:
        out.errors.append(str(e))
        return out
    out.model = model
    out.errors, out.warnings = physical_problems(model)
    return out


def check_hands(hands_cfg: Mapping[str, Any], base_dir: str | Path) -> dict[str, HandCheck]:
    """:func:`check_hand` of every hand in ``hands.build`` that has a registry entry (the config check
    reports the others), in build order."""
    registry = hands_cfg.get("registry") or {}
    out: dict[str, HandCheck] = {}
    for name in hands_cfg.get("build") or []:
        if name not in registry:
            continue
        try:
            spec = HandSpec.from_config(name, registry[name], base_dir=base_dir)
        except ConfigError as e:
            out[name] = HandCheck(name, errors=[str(e)])
            continue
        out[name] = check_hand(spec)
    return out
