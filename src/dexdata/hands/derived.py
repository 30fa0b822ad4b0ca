"""Quantities derived from a hand model that several stages share: the reference configuration, the
direction that closes the hand, the links' closing motion (screws), the palmar direction and the
finger links. Actuated-joint order is :class:`dexdata.hands.kinematics.HandKinematics`'.
"""

from __future__ import annotations

import numpy as np
import torch

from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import HandModel, link_names
from dexdata.hands.registry import HandSpec


def reference_configuration(kin) -> torch.Tensor:
    """(1, A) actuated values: 0 clipped into the limits."""
    lo, hi = kin.joint_limits()
    return torch.clamp(torch.zeros_like(lo), lo, hi)[None]


def closing_direction(kin) -> torch.Tensor:
    """(A,) +1 / -1 / 0 per actuated joint: the direction that closes the hand (see module doc)."""
    lo, hi = kin.joint_limits()
    mid, span = lo + hi, (hi - lo).clamp_min(1e-9)
    sign = torch.sign(mid)
    sign[mid.abs() < 0.1 * span] = 0.0
    return sign


def link_motion_screws(model: HandModel, eps: float = 1e-4) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Per link: (unit rotation axis, point on the axis, angular speed) of the closing motion,
    all in the link's own frame at the reference configuration."""
    kin = HandKinematics(model, dtype=torch.float64)
    q0 = reference_configuration(kin)
    q1 = q0 + eps * closing_direction(kin)[None]
    lo, hi = kin.joint_limits()
    q1 = torch.minimum(torch.maximum(q1, lo), hi)
    p0, r0 = (t[0].numpy() for t in kin.forward(q0))
    p1, r1 = (t[0].numpy() for t in kin.forward(q1))
    screws = {}
    for i, name in enumerate(kin.link_names):
        rel = r0[i].T @ r1[i]
        omega = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / (2 * eps)
        b = r0[i].T @ (p1[i] - p0[i]) / eps
        speed = float(np.linalg.norm(omega))
        if speed < 1e-6:
            screws[name] = (np.zeros(3), np.zeros(3), 0.0)
            continue
        axis = omega / speed
        point = np.cross(omega, b) / speed**2
        screws[name] = (axis, point, speed)
    return screws


def palm_direction(model: HandModel, spec: HandSpec) -> np.ndarray:
    """Unit palmar direction in the palm frame: mean closing velocity of the non-thumb tips."""
    kin = HandKinematics(model, dtype=torch.float64)
    q0 = reference_configuration(kin)
    q1 = q0 + 1e-4 * closing_direction(kin)[None]
    p0, r0 = (t[0].numpy() for t in kin.forward(q0))
    p1, _ = (t[0].numpy() for t in kin.forward(q1))
    idx = {n: i for i, n in enumerate(kin.link_names)}
    palm = idx[spec.palm_link]
    tips = [t for t in spec.fingertips if t != spec.thumb_tip] or list(spec.fingertips)
    v = sum(r0[palm].T @ (p1[idx[t]] - p0[idx[t]]) for t in tips)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError(f"hand {spec.name!r}: closing motion does not move the fingertips")
    return v / n


def finger_links(model: HandModel, spec: HandSpec) -> list[str]:
    """Links on the chains from the palm to each fingertip (palm excluded), in model order."""
    parent = {j.child: j.parent for j in model.joints}
    keep: set[str] = set()
    for tip in spec.fingertips:
        link = tip
        while link != spec.palm_link and link in parent:
            keep.add(link)
            link = parent[link]
    return [n for n in link_names(model) if n in keep]
