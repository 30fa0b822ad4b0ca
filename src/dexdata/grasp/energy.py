"""The grasp energy of the Dex1B appendix (DexGraspNet's terms over warp kernels).

    E = E_fc + w_dis E_dis + w_sdf E_sdf + w_self E_self + w_joint E_joint

- E_fc: differentiable force closure ||G c||_2 over the n chosen contact points x_i (relative to
  the object origin) and the object's outward surface normals c_i at their closest surface points
  (normals are constants of the step, as in DexGraspNet);
- E_dis: sum of |signed distance| of the chosen contact points to the object surface;
- E_sdf: sum over spheres of relu(r - SDF(c)), the worst of the object and every scene mesh
  (the table) counting per sphere (:mod:`dexdata.kernels.penetration`);
- E_self: sum of relu(r_i + r_j - |c_i - c_j|) over spheres of non-adjacent links;
- E_joint: sum of joint-limit violations.

Default weights are the paper's: w_sdf 100, w_dis 100, w_self 10, w_joint 1.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch

from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
from dexdata.grasp.tws import task_wrench_energy
from dexdata.kernels.contact import surface_contact
from dexdata.kernels.joint_limits import joint_limit_violation
from dexdata.kernels.penetration import sphere_penetration
from dexdata.kernels.self_penetration import self_penetration

TERMS = ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint")


@dataclass(frozen=True)
class EnergyWeights:
    fc: float = 1.0
    dis: float = 100.0
    sdf: float = 100.0
    self_: float = 10.0
    joint: float = 1.0

    @staticmethod
    def from_config(cfg: dict) -> "EnergyWeights":
        names = {f.name.rstrip("_"): f.name for f in fields(EnergyWeights)}
        unknown = set(cfg) - set(names)
        if unknown:
            raise ValueError(f"unknown energy weights {sorted(unknown)} (known: {sorted(names)})")
        return EnergyWeights(**{names[k]: float(v) for k, v in cfg.items()})


def force_closure(points_obj: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """||G c||_2 (B,) for contact points (B, n, 3) (object frame, m) and unit normals (B, n, 3).

    G c = [sum_i c_i ; sum_i x_i x c_i]: zero when the normal forces can balance each other.
    """
    force = normals.sum(1)
    torque = torch.cross(points_obj, normals, dim=-1).sum(1)
    return torch.cat([force, torque], dim=-1).norm(dim=-1)


class GraspEnergy:
    """Energies of a batch of B grasps against their objects and the scene.

    Args:
        hand: the hand's tensors.
        bank: a :class:`dexdata.kernels.meshes.MeshBank` with every object mesh (posed in the world
            frame) and the scene meshes.
        object_index: (B,) int32, each grasp's object mesh in ``bank``.
        scene_indices: (M,) int32, meshes every grasp collides with (the table); may be empty.
        object_origin_world: (B, 3) the object origins (torques are taken about them).
        weights: the term weights.
        max_dist_m: BVH query radius for the distance queries.
        task_wrenches: for the articulation task, ``(targets (1 or B, K, 6), torque_scale_m)`` of
            :mod:`dexdata.grasp.tws` with torques about ``object_origin_world`` (a point on the
            joint axis): the term ``e_tws`` then replaces ``e_fc`` (weighted by ``weights.fc``),
            as in the paper's E_arti.
    """
    def __init__(self, hand: HandGeometry, bank, object_index: torch.Tensor, scene_indices: torch.Tensor,
                 object_origin_world: torch.Tensor, weights: EnergyWeights = EnergyWeights(),
                 max_dist_m: float = 1.0, task_wrenches: tuple[torch.Tensor, float] | None = None):
        self.hand = hand
        self.bank = bank
        self.object_index = object_index
        self.scene_indices = scene_indices
        self.object_origin_world = object_origin_world
        self.weights = weights
        self.max_dist_m = float(max_dist_m)
        self.task_wrenches = task_wrenches

    def terms(self, root_pos_world: torch.Tensor, root_rot6d: torch.Tensor, q: torch.Tensor,
              contact_ids: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each term (B,) and the weighted total ``energy`` (B,), differentiable in the pose."""
        rot = rot6d_to_matrix(root_rot6d)
        link_pos, link_rot = self.hand.links(root_pos_world, rot, q)
        centers = self.hand.spheres_world(link_pos, link_rot)
        points, _ = self.hand.contacts_world(link_pos, link_rot, contact_ids)
        dist, normals, _ = surface_contact(points, self.bank, self.object_index, self.max_dist_m)
        if self.task_wrenches is None:
            task = {"e_fc": force_closure(points - self.object_origin_world[:, None], normals.detach())}
        else:

            targets, scale = self.task_wrenches
            # the object frame here is the world frame shifted to the reference point (no rotation)
            task = {"e_tws": task_wrench_energy(points - self.object_origin_world[:, None], normals.detach(), targets,
                                                torch.zeros_like(self.object_origin_world), torque_scale_m=scale)}
        out = {
            **task,
            "e_dis": dist.abs().sum(1),
            "e_sdf": sphere_penetration(centers, self.hand.sphere_radius, self.bank, self.object_index,
                                        self.scene_indices, self.max_dist_m),
            "e_self": self_penetration(centers, self.hand.sphere_radius, self.hand.sphere_pair_groups),
            "e_joint": joint_limit_violation(q, self.hand.lower, self.hand.upper),
        }
        w = self.weights
        task_term = out["e_fc"] if "e_fc" in out else out["e_tws"]
        out["energy"] = (w.fc * task_term + w.dis * out["e_dis"] + w.sdf * out["e_sdf"]
                         + w.self_ * out["e_self"] + w.joint * out["e_joint"])
        return out
