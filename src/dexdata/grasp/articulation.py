"""Key poses for the articulation task: grasps of an articulated object's moving part.

An articulated object (``assets/articulated/<id>``, :mod:`dexdata.objects.articulated`) stands on
the table with its object frame at the world origin (z = 0 its bottom), every joint closed. Its
link meshes, posed by forward kinematics of its URDF, form the scene: the interactable link is the
"object" of the energy (contacts, E_dis, the task wrench), every other link and the table are
scene meshes the hand must not penetrate (E_sdf). The energy is the paper's

    E_arti = E_tws + w_dis E_dis + w_sdf E_sdf + w_j E_j + w_s E_s

with the task wrench space of the interactable joint (:mod:`dexdata.grasp.tws`: revolute, the
opening torque about the joint axis plus forces; prismatic, forces in a 30 degree cone around the
opening direction), torques about the joint origin. Starts face the handle from outside: the palm
centre ``distance_lower_m``-``distance_upper_m`` off the handle point along its pull direction
tilted by up to ``theta_upper``, palm towards the handle, random roll, joints as the grasp starts.
The same annealing optimiser as the seed stage runs them; a key pose is kept when every
``keep`` threshold holds (``max_e_tws`` for the task term).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh

from dexdata.grasp.batch import within_limits
from dexdata.grasp.energy import EnergyWeights, GraspEnergy
from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
from dexdata.grasp.init import palm_facing_starts, tilted_inward
from dexdata.grasp.optimizer import AnnealingParams, optimise
from dexdata.grasp.tws import target_wrenches
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import movable_joints
from dexdata.hands.urdf import parse_urdf
from dexdata.kernels.meshes import MeshBank
from dexdata.objects.articulated import read_articulation, URDF_FILE
from dexdata.seeding import derive_seed, make_rng

log = logging.getLogger(__name__)

ARTI_TERMS = ("e_tws", "e_dis", "e_sdf", "e_self", "e_joint")


@dataclass
class ArticulatedScene:
    """One articulated object on the table, closed (world frame = object frame)."""
    object_id: str
    folder: Path
    meta: dict
    interactable: dict
    link_meshes_world: dict[str, trimesh.Trimesh]

    @property
    def moving_mesh(self) -> trimesh.Trimesh:
        return self.link_meshes_world[self.interactable["link"]]

    def static_meshes(self) -> list[trimesh.Trimesh]:
        return [m for name, m in self.link_meshes_world.items() if name != self.interactable["link"]]

    def merged_mesh(self) -> trimesh.Trimesh:
        return trimesh.util.concatenate(list(self.link_meshes_world.values()))


def load_articulated_scene(folder: str | Path) -> ArticulatedScene:
    """Link meshes of an articulated object folder posed at its initial joint values."""
    folder = Path(folder)
    meta = read_articulation(folder)
    model = parse_urdf(folder / URDF_FILE, name=folder.name)
    moving = movable_joints(model)
    model.actuated = [j.name for j in moving]
    model.locked = {}
    kin = HandKinematics(model, dtype=torch.float64)
    initial = {j["name"]: j.get("initial", 0.0) for j in meta["joints"]}
    q = torch.tensor([[float(initial.get(j.name) or 0.0) for j in moving]], dtype=torch.float64)
    pos, rot = kin.forward(q)
    meshes = {}
    for k, name in enumerate(kin.link_names):
        entry = next((link for link in meta["links"] if link["name"] == name), None)
        if entry is None or not entry.get("mesh"):
            continue
        path = folder / entry["mesh"]
        if not path.is_file():
            raise FileNotFoundError(f"{path}: link mesh of {name!r} is missing")
        mesh = trimesh.load(path, force="mesh", process=False)
        t = np.eye(4)
        t[:3, :3] = rot[0, k].numpy()
        t[:3, 3] = pos[0, k].numpy()
        mesh.apply_transform(t)
        meshes[name] = mesh
    inter = meta["interactable"]
    if inter["link"] not in meshes:
        raise ValueError(f"{folder}: the interactable link {inter['link']!r} has no mesh")
    return ArticulatedScene(folder.name, folder, meta, inter, meshes)


def handle_starts(hand: HandGeometry, handle_world: np.ndarray, pull_dir_world: np.ndarray, n: int,
                  rng: np.random.Generator, distance_m: tuple[float, float], theta_max_rad: float,
                  closed_fraction: float, jitter: float, num_contacts: int) -> dict[str, torch.Tensor]:
    """``n`` starts with the palm facing the handle from outside (see the module docstring)."""
    u = np.asarray(pull_dir_world, float)
    u = u / np.linalg.norm(u)
    approach = tilted_inward(np.repeat(u[None], n, axis=0), rng, -theta_max_rad, theta_max_rad)
    return palm_facing_starts(hand, handle_world, approach, rng, distance_m, closed_fraction, jitter, num_contacts)[0]


def optimise_articulated(hand: HandGeometry, scene: ArticulatedScene, cfg: dict[str, Any], seed: int,
                         table: trimesh.Trimesh) -> dict[str, np.ndarray]:
    """Optimise ``cfg["grasps_per_object"]`` key poses on one articulated object."""
    n = int(cfg["grasps_per_object"])
    inter = scene.interactable
    init = cfg.get("init", {})
    rng = make_rng(seed, "arti_init", hand.name, scene.object_id)
    starts = handle_starts(hand, np.asarray(inter["handle_pos_obj_m"]), np.asarray(inter["handle_pull_dir_obj"]), n,
                           rng, (float(init.get("distance_lower_m", 0.03)), float(init.get("distance_upper_m", 0.06))),
                           float(init.get("theta_upper", np.pi / 6)), float(init.get("closed_fraction", 0.1)),
                           float(init.get("jitter_strength", 0.1)), int(init.get("num_contacts", 4)))
    meshes = [scene.moving_mesh] + scene.static_meshes() + [table]
    bank = MeshBank.from_trimesh(meshes, hand.device)
    dev = hand.device
    obj = torch.zeros(n, device=dev, dtype=torch.int32)
    scene_idx = torch.arange(1, len(meshes), device=dev, dtype=torch.int32)
    origin = torch.as_tensor(np.asarray(inter["origin_obj_m"], float), device=dev, dtype=torch.float32).expand(n, 3)
    targets = target_wrenches(inter["type"], inter["axis_obj"], inter["origin_obj_m"], float(inter["opening_sign"]),
                              int(cfg.get("num_targets", 32)), rng=derive_seed(seed, "tws", scene.object_id),
                              device=dev)
    # the targets' torques are about origin_obj; the energy takes points relative to it
    energy = GraspEnergy(hand, bank, obj, scene_idx, origin.contiguous(),
                         EnergyWeights.from_config(cfg.get("weights", {})), float(cfg.get("max_dist_m", 1.0)),
                         task_wrenches=(targets[None], float(cfg.get("torque_scale_m", 0.1))))
    anneal = AnnealingParams.from_config({**cfg.get("annealing", {}), "steps": int(cfg["steps"])})
    gen = torch.Generator(device=dev)
    gen.manual_seed(derive_seed(seed, "arti_opt", hand.name, scene.object_id) % (2**63))
    t0 = time.perf_counter()
    res = optimise(energy, starts["root_pos_world"], starts["root_rot6d"], starts["q"], starts["contact_ids"],
                   anneal, gen, log_every=max(1, anneal.steps // 5))
    out = {"root_pos": res.root_pos_world.cpu().numpy(),
           "root_rot": rot6d_to_matrix(res.root_rot6d).detach().cpu().numpy(),
           "q": res.q.cpu().numpy(), "contacts": res.contact_ids.cpu().numpy(), "valid": res.valid.cpu().numpy(),
           "seconds": time.perf_counter() - t0}
    for k in (*ARTI_TERMS, "energy"):
        out[k] = res.terms[k].cpu().numpy()
    return out


def keep_mask(res: dict[str, np.ndarray], keep: dict[str, float]) -> np.ndarray:
    """Valid key poses whose every listed ``max_<term>`` holds (the seed stage's rule)."""
    terms = {k: torch.as_tensor(res[k]) for k in (*ARTI_TERMS, "energy")}
    return (within_limits(terms, keep, "articulation.keep") & torch.as_tensor(res["valid"]).bool()).numpy()


