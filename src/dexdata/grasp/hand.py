"""A hand as the optimiser sees it: FK, collision spheres, contact candidates, limits (torch).

Built once per hand from its asset folders (``assets/hands/<hand>/{model,spheres,contacts}``).
Everything lives on one torch device, passed in.

Pose parameters of a batch of B hands: ``root_pos_world`` (B, 3) m, ``root_rot6d`` (B, 6) (the first
two columns of the rotation matrix, Zhou et al. 2019: continuous, Gram-Schmidt back to SO(3)), and
``q`` (B, A) rad (actuated joints; mimic joints follow).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch

from dexdata.hands import derived as hand_derived
from dexdata.hands import folders as hand_folders
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.registry import HandSpec
from dexdata.kernels.self_penetration import SpherePairGroups, group_pairs
from dexdata.kernels.self_penetration import nonadjacent_sphere_pairs
from dexdata.kernels.transform import sphere_centers, SphereLayout


def rot6d_to_matrix(rot6d: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3): columns a, b -> Gram-Schmidt (x, y, z = x cross y)."""
    a, b = rot6d[:, :3], rot6d[:, 3:]
    x = torch.nn.functional.normalize(a, dim=-1)
    y = torch.nn.functional.normalize(b - (x * b).sum(-1, keepdim=True) * x, dim=-1)
    z = torch.cross(x, y, dim=-1)
    return torch.stack([x, y, z], dim=-1)


def matrix_to_rot6d(rot: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) -> (B, 6): the first two columns."""
    return torch.cat([rot[:, :, 0], rot[:, :, 1]], dim=-1)


def matrix_to_quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """(B, 3, 3) -> (B, 4) unit quaternions, w >= 0."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(rot).as_quat()
    q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def _drop_rest_overlaps(pairs: np.ndarray, sphere_link: np.ndarray, centers_link: np.ndarray, radii: np.ndarray,
                        link_pos: np.ndarray, link_rot: np.ndarray, tol_m: float = 1e-4) -> np.ndarray:
    """Sphere pairs (P, 2) without those that already overlap at the reference configuration.

    Spheres of links two joints apart (a finger's proximal link and the palm around its tiny
    knuckle) or of neighbouring fingers can overlap by construction (spheres may reach up to the fit
    tolerance outside their link); such a pair would add a constant to E_self that no pose can
    remove. Like a robot description's "disabled collisions at the default pose", those pairs are
    dropped; every other pair of the same links stays.
    """
    if len(pairs) == 0:
        return pairs
    world = np.einsum("sij,sj->si", link_rot[sphere_link], centers_link) + link_pos[sphere_link]
    d = np.linalg.norm(world[pairs[:, 0]] - world[pairs[:, 1]], axis=1)
    overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - d > tol_m
    return np.ascontiguousarray(pairs[~overlap])


# self-collision pairs: sampled configurations, and how close a pair must come in one of them to stay
REACHABLE_SAMPLES = 4096
REACHABLE_MARGIN_M = 0.02


def _drop_never_close(pairs: np.ndarray, kin: HandKinematics, sphere_link: np.ndarray, centers_link: np.ndarray,
                      radii: np.ndarray, samples: int = REACHABLE_SAMPLES, margin_m: float = REACHABLE_MARGIN_M,
                      seed: int = 0) -> np.ndarray:
    """Sphere pairs that come within ``margin_m`` of touching in at least one of ``samples`` joint
    configurations drawn uniformly within the limits (a fixed seed: the same pairs every time).

    The "never in collision" pass of MoveIt's setup assistant, per sphere pair: a Shadow hand has
    25,000 non-adjacent sphere pairs, most of which (a thumb tip and the little finger's base) no
    joint configuration brings near each other; testing only the reachable ones makes E_self several
    times cheaper without changing its value on any sampled configuration.
    """
    if len(pairs) == 0 or kin.num_actuated == 0:
        return pairs
    gen = torch.Generator().manual_seed(seed)
    lo, hi = (t.cpu().to(torch.float32) for t in kin.joint_limits())
    link = torch.as_tensor(sphere_link, dtype=torch.long)
    c_link = torch.as_tensor(centers_link, dtype=torch.float32)
    reach = torch.as_tensor(radii, dtype=torch.float32)
    pr = torch.as_tensor(pairs, dtype=torch.long)
    slack = reach[pr[:, 0]] + reach[pr[:, 1]] + margin_m
    close = torch.zeros(len(pr), dtype=torch.bool)
    cpu_kin = kin if kin.device.type == "cpu" and kin.dtype == torch.float32 else HandKinematics(kin.model)
    with torch.no_grad():
        for start in range(0, samples, 256):
            n = min(256, samples - start)
            q = lo + torch.rand(n, len(lo), generator=gen) * (hi - lo)
            pos, rot = cpu_kin.forward(q)
            c = torch.einsum("bsij,sj->bsi", rot[:, link], c_link) + pos[:, link]
            d = (c[:, pr[:, 0]] - c[:, pr[:, 1]]).norm(dim=-1)
            close |= (d < slack).any(0)
    return np.ascontiguousarray(pairs[close.numpy()])


@dataclass
class HandGeometry:
    """Tensors of one hand on one device (see the module docstring)."""
    name: str
    spec: HandSpec
    kin: HandKinematics
    joint_names: list[str]
    sphere_link: torch.Tensor  # (S,) long: index into kin.link_names
    sphere_center_link: torch.Tensor  # (S, 3) m
    sphere_radius: torch.Tensor  # (S,) m
    sphere_pairs: torch.Tensor  # (P, 2) int32: sphere pairs on non-adjacent links
    contact_link: torch.Tensor  # (C,) long
    contact_point_link: torch.Tensor  # (C, 3) m
    contact_normal_link: torch.Tensor  # (C, 3)
    lower: torch.Tensor  # (A,) rad
    upper: torch.Tensor  # (A,) rad
    palm_index: int
    palm_dir_palm: torch.Tensor  # (3,) unit palmar direction in the palm frame
    palm_center_root: torch.Tensor  # (3,) palm contact centroid in the root frame at the reference pose
    palm_dir_root: torch.Tensor  # (3,) palmar direction in the root frame at the reference pose
    closing: torch.Tensor  # (A,) +1/-1/0: direction that closes the hand
    device: torch.device
    # sphere_pairs grouped by link pair, for the grouped self-penetration kernel
    sphere_pair_groups: SpherePairGroups | None = None
    # spheres sorted by link for the sphere-centre kernels (None: the torch path)
    sphere_layout: object | None = None

    def __post_init__(self):
        link_np = self.sphere_link.cpu().numpy()
        if self.sphere_layout is None and (len(link_np) < 2 or (np.diff(link_np) >= 0).all()):
            self.sphere_layout = SphereLayout(link_np, self.sphere_center_link.cpu().numpy(),
                                              len(self.kin.link_names), self.device)
        if self.sphere_pair_groups is None:
            self.sphere_pair_groups = group_pairs(
                self.sphere_pairs.cpu().numpy(), self.sphere_link.cpu().numpy(),
                self.sphere_center_link.cpu().numpy(), self.sphere_radius.cpu().numpy(), self.device)

    @property
    def num_dof(self) -> int:
        return len(self.joint_names)

    @property
    def num_spheres(self) -> int:
        return int(self.sphere_radius.shape[0])

    @property
    def num_contacts(self) -> int:
        return int(self.contact_link.shape[0])

    @staticmethod
    def read_parts(hand_dir: str | Path) -> dict:
        """The plain data a HandGeometry is made of (spec, model, sphere and contact tables),
        read from ``assets/hands/<hand>/``; picklable, so it can travel to another machine."""
        hand_dir = Path(hand_dir)
        spec, model, _ = hand_folders.load_model_dir(hand_dir / "model")
        spheres = pq.read_table(hand_dir / "spheres" / hand_folders.SPHERES_FILE).to_pydict()
        contacts = pq.read_table(hand_dir / "contacts" / hand_folders.CONTACTS_FILE).to_pydict()
        if not spheres["link"]:
            raise ValueError(f"{hand_dir}: hand has no collision spheres")
        if not contacts["link"]:
            raise ValueError(f"{hand_dir}: hand has no contact candidates")
        return {"spec": spec, "model": model, "spheres": spheres, "contacts": contacts}

    @staticmethod
    def load(hand_dir: str | Path, device: str | torch.device = "cpu") -> "HandGeometry":
        """From ``assets/hands/<hand>/`` (its model, spheres and contacts sub-folders)."""
        return HandGeometry.from_parts(HandGeometry.read_parts(hand_dir), device)

    @staticmethod
    def from_parts(parts: dict, device: str | torch.device = "cpu") -> "HandGeometry":
        """From :meth:`read_parts`' dictionary, on ``device``."""
        spec, model, spheres, contacts = parts["spec"], parts["model"], parts["spheres"], parts["contacts"]
        device = torch.device(device)
        kin = HandKinematics(model, device=device, dtype=torch.float32)
        index = {n: i for i, n in enumerate(kin.link_names)}
        f32 = dict(device=device, dtype=torch.float32)
        sphere_link = np.array([index[n] for n in spheres["link"]])
        parent = np.full(len(kin.link_names), -1)
        for j in model.joints:
            parent[index[j.child]] = index[j.parent]
        pairs = nonadjacent_sphere_pairs(sphere_link, parent)
        lo, hi = kin.joint_limits()
        kin64 = HandKinematics(model, dtype=torch.float64)
        ref = hand_derived.reference_configuration(kin64)
        pos, rot = kin64.forward(ref)
        pairs = _drop_rest_overlaps(pairs, sphere_link, np.asarray(spheres["center_link_m"]),
                                    np.asarray(spheres["radius_m"]), pos[0].numpy(), rot[0].numpy())
        pairs = _drop_never_close(pairs, HandKinematics(model), sphere_link, np.asarray(spheres["center_link_m"]),
                                  np.asarray(spheres["radius_m"]))
        palm = index[spec.palm_link]
        palm_pts = np.array([p for n, p in zip(contacts["link"], contacts["point_link_m"]) if n == spec.palm_link])
        centre_palm = palm_pts.mean(0) if len(palm_pts) else np.zeros(3)
        centre_root = rot[0, palm].numpy() @ centre_palm + pos[0, palm].numpy()
        palm_dir = hand_derived.palm_direction(model, spec)
        return HandGeometry(
            name=spec.name, spec=spec, kin=kin, joint_names=list(kin.actuated_names),
            sphere_link=torch.as_tensor(sphere_link, device=device, dtype=torch.long),
            sphere_center_link=torch.as_tensor(np.asarray(spheres["center_link_m"]), **f32),
            sphere_radius=torch.as_tensor(np.asarray(spheres["radius_m"]), **f32),
            sphere_pairs=torch.as_tensor(pairs, device=device, dtype=torch.int32),
            contact_link=torch.as_tensor([index[n] for n in contacts["link"]], device=device, dtype=torch.long),
            contact_point_link=torch.as_tensor(np.asarray(contacts["point_link_m"]), **f32),
            contact_normal_link=torch.as_tensor(np.asarray(contacts["normal_link"]), **f32),
            lower=lo.to(device), upper=hi.to(device), palm_index=palm,
            palm_dir_palm=torch.as_tensor(palm_dir, **f32),
            palm_center_root=torch.as_tensor(centre_root, **f32),
            palm_dir_root=torch.as_tensor(rot[0, palm].numpy() @ palm_dir, **f32),
            closing=hand_derived.closing_direction(kin).to(device), device=device,
        )

    def links(self, root_pos_world: torch.Tensor, root_rot_world: torch.Tensor, q: torch.Tensor):
        """Link positions (B, L, 3) and rotations (B, L, 3, 3) in the world frame."""
        return self.kin.forward(q, root_pos_world, root_rot_world)

    def spheres_world(self, link_pos: torch.Tensor, link_rot: torch.Tensor) -> torch.Tensor:
        """(B, S, 3) sphere centres in the world frame."""
        if self.sphere_layout is not None and link_pos.dtype == torch.float32:

            return sphere_centers(link_pos, link_rot, self.sphere_layout)
        r = link_rot[:, self.sphere_link]  # (B, S, 3, 3): spheres not sorted by link, or float64
        return torch.einsum("bsij,sj->bsi", r, self.sphere_center_link) + link_pos[:, self.sphere_link]

    def contacts_world(self, link_pos: torch.Tensor, link_rot: torch.Tensor, contact_ids: torch.Tensor):
        """(B, n, 3) positions and (B, n, 3) normals of the chosen candidates ``contact_ids`` (B, n)."""
        links = self.contact_link[contact_ids]  # (B, n)
        b = torch.arange(contact_ids.shape[0], device=contact_ids.device)[:, None]
        r = link_rot[b, links]  # (B, n, 3, 3)
        p = torch.einsum("bnij,bnj->bni", r, self.contact_point_link[contact_ids]) + link_pos[b, links]
        n = torch.einsum("bnij,bnj->bni", r, self.contact_normal_link[contact_ids])
        return p, n
