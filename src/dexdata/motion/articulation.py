"""Articulation demonstrations: a key pose on a moving part -> a trajectory that opens it.

The start, reach, close and squeeze stages are the lift's (:func:`dexdata.motion.lift.plan_approach`,
with the whole articulated object, every link at its closed value, as the obstacle the reach
avoids). The task stage then moves the root as if it were rigidly attached to the part
(smooth-step profile, joint targets held squeezed):

* revolute: the root turns about the joint axis line (through ``origin_obj_m`` along
  ``opening_sign * axis_obj``) by ``open_rad + open_margin_rad``; its position rotates about the line
  and its orientation with it, so the fingers keep their grip on the part;
* prismatic: the root translates along ``opening_sign * axis_obj`` by ``open_m + open_margin_m``,
  limited to the joint's travel left in the opening direction.

The world frame is the articulated object's frame (it stands at the origin on the table).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from dexdata.grasp.hand import HandGeometry
from dexdata.motion.lift import (
    KeyPoses,
    LiftTrajectoryParams,
    assemble,
    empty_plan,
    plan_approach,
    post_frames,
    smoothstep,
)
from dexdata.objects.items import table_mesh
from dexdata.params import from_config


@dataclass(frozen=True)
class OpeningParams:
    open_rad: float = 0.5  # the paper's articulation target for revolute parts
    open_margin_rad: float = 0.1
    open_m: float = 0.1  # prismatic parts (or the travel left, when smaller)
    open_margin_m: float = 0.02

    @classmethod
    def from_config(cls, cfg: dict) -> "OpeningParams":
        return from_config(cls, cfg)


def opening_amount(interactable: dict, params: OpeningParams) -> float:
    """How far the hand moves the part: rad (revolute) or m (prismatic), >= 0."""
    sign = float(interactable["opening_sign"])
    closed = float(interactable["closed"])
    limit = interactable["upper"] if sign > 0 else interactable["lower"]
    travel = abs(float(limit) - closed) if limit is not None else np.inf
    if interactable["type"] == "prismatic":
        return float(min(params.open_m + params.open_margin_m, travel))
    return float(min(params.open_rad + params.open_margin_rad, travel))


def plan_articulation(hand: HandGeometry, keys: KeyPoses, scene, rng: np.random.Generator,
                      params: LiftTrajectoryParams = LiftTrajectoryParams(),
                      opening: OpeningParams = OpeningParams()) -> dict[str, np.ndarray]:
    """Trajectories of N key poses on one articulated object (``scene``:
    :class:`dexdata.grasp.articulation.ArticulatedScene`). Returns as :func:`plan_lift`."""
    if len(keys.q) == 0:
        return empty_plan(hand, params)
    inter = scene.interactable
    axis = np.asarray(inter["axis_obj"], float)
    axis = axis / np.linalg.norm(axis) * float(inter["opening_sign"])
    origin = np.asarray(inter["origin_obj_m"], float)
    app = plan_approach(hand, keys, [scene.merged_mesh()], np.zeros(len(keys.q), int), table_mesh(), rng, params)
    n_post = post_frames(params)
    amount = smoothstep(n_post) * opening_amount(inter, opening)  # (P,)
    key_pos = np.asarray(keys.root_pos_world, float)
    key_rot = np.asarray(keys.root_rot_world, float)
    if inter["type"] == "prismatic":
        post_pos = key_pos[:, None] + amount[None, :, None] * axis
        post_rot = np.repeat(key_rot[:, None], n_post, axis=1)
    else:
        turn = Rotation.from_rotvec(amount[:, None] * axis[None]).as_matrix()  # (P, 3, 3)
        post_pos = np.einsum("pij,nj->npi", turn, key_pos - origin) + origin
        post_rot = np.einsum("pij,njk->npik", turn, key_rot)
    post_q = np.repeat(app["q_squeezed"][:, None], n_post, axis=1)
    return assemble(app, post_pos, post_rot, post_q, params)
