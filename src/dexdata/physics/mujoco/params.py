"""The MuJoCo backend's own contact and stepping constants: :class:`MujocoParams`.

MuJoCo-specific (no SAPIEN counterpart), so not in :mod:`dexdata.physics.params`. The defaults are
the mapping of docs/simulate.md ("The mujoco backend"); a calibration
(``benchmarks/mujoco_calibration.py``) passes other values through
``MujocoBackend(mujoco=MujocoParams(...))`` without editing code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any


CONES = ("elliptic", "pyramidal")  # MuJoCo's friction cones (option.cone)


@dataclass(frozen=True)
class MujocoParams:
    """Contact and stepping constants of every MuJoCo model the backend builds (hand, object, table).

    Attributes:
        solref: contact ``solref`` (time constant [s], damping ratio) on every geom; damping
            ratio 2 is overdamped (restitution 0).
        solimp: contact ``solimp`` (dmin, dmax, width [m], midpoint, power) on every geom.
        condim: contact dimensionality (3 sliding; 4 + torsional; 6 + rolling).
        torsional_friction_m: torsional friction coefficient [m] (condim >= 4).
        rolling_friction: rolling friction coefficient (condim 6).
        margin_m: geom ``margin`` [m] (``gap`` stays 0: MuJoCo adds both geoms' margins).
        substeps: MuJoCo steps per ``SimParams`` time step.
        impratio: MuJoCo's ``option.impratio``, the ratio of frictional to normal constraint
            impedance (elliptic cones; > 1 makes friction harder, less slip under the same normal force).
        noslip_iterations: MuJoCo's ``option.noslip_iterations``: iterations of the no-slip
            post-solve that removes the soft friction constraints' creep (0: off, MuJoCo's default).
        cone: MuJoCo's ``option.cone``, the friction cone: ``"elliptic"`` (the default) or
            ``"pyramidal"`` (MuJoCo's own default; PhysX's patch friction is a pyramid too).
    """

    # 32 substeps (3200 Hz), a time constant of 2 of them and impratio 10: the label agreement study's
    # setting (docs/simulate.md, "Label agreement study": 91.2% / kappa 0.82 on 1,108 held-out lifts;
    # 88.6% / 0.77 with impratio 1, 16 substeps and 0.00125 s the first calibration's)
    solref: tuple[float, float] = (0.000625, 2.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    condim: int = 4
    torsional_friction_m: float = 0.01
    rolling_friction: float = 0.0
    margin_m: float = 0.0
    substeps: int = 32
    impratio: float = 10.0
    noslip_iterations: int = 0
    cone: str = "elliptic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "solref", tuple(float(v) for v in self.solref))
        object.__setattr__(self, "solimp", tuple(float(v) for v in self.solimp))
        if len(self.solref) != 2 or not all(math.isfinite(v) for v in self.solref):
            raise ValueError(f"MujocoParams.solref must be 2 finite numbers, got {self.solref}")
        if len(self.solimp) != 5 or not all(math.isfinite(v) for v in self.solimp):
            raise ValueError(f"MujocoParams.solimp must be 5 finite numbers, got {self.solimp}")
        if not 0 < self.solimp[0] <= self.solimp[1] < 1:
            raise ValueError(f"MujocoParams.solimp: need 0 < dmin <= dmax < 1, got {self.solimp[:2]}")
        if self.condim not in (1, 3, 4, 6):
            raise ValueError(f"MujocoParams.condim must be 1, 3, 4 or 6, got {self.condim}")
        if not (self.torsional_friction_m >= 0 and self.rolling_friction >= 0 and self.margin_m >= 0):
            raise ValueError("MujocoParams: friction coefficients and margin_m must be >= 0")
        if not self.impratio >= 1:
            raise ValueError(f"MujocoParams.impratio must be >= 1, got {self.impratio}")
        if not (isinstance(self.noslip_iterations, int) and self.noslip_iterations >= 0):
            raise ValueError(f"MujocoParams.noslip_iterations must be an integer >= 0, got {self.noslip_iterations!r}")
        if self.cone not in CONES:
            raise ValueError(f"MujocoParams.cone must be one of {', '.join(CONES)}, got {self.cone!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"MujocoParams.substeps must be an integer >= 1, got {self.substeps!r}")

    def label(self) -> str:
        """A short text of the fields that differ from the defaults ("defaults" if none)."""
        default = MujocoParams()
        diff = [f"{k}={v}" for k, v in self.__dict__.items() if v != getattr(default, k)]
        return ", ".join(diff) or "defaults"


DEFAULT_MUJOCO = MujocoParams()


def as_mujoco_params(value: MujocoParams | Mapping[str, Any] | None) -> MujocoParams:
    """``value`` as :class:`MujocoParams`: itself, the defaults (None), or a mapping of its fields
    (config ``simulate.mujoco``; missing fields keep their defaults, lists become tuples).

    Raises:
        ValueError: a key that is not a field (the message lists the fields), or a bad value.
    """
    if value is None:
        return DEFAULT_MUJOCO
    if isinstance(value, MujocoParams):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"MuJoCo parameters must be a mapping of MujocoParams fields, got {type(value).__name__}")
    known = [f.name for f in fields(MujocoParams)]
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise ValueError(f"MuJoCo parameters: unknown keys {unknown}; known: {', '.join(known)}")
    return MujocoParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
