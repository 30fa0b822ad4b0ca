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


@dataclass(frozen=True)
class ArticulatedCloud:
    """Surface points of an articulated object (closed, object frame = world frame), the moving
    part told apart: even rows lie on the interactable link, odd rows on the other links, each
    half in farthest-point order, so the first K rows are an even subsample of both."""
    points_obj_m: np.ndarray  # (N, 3)
    normals_obj: np.ndarray  # (N, 3) outward unit normals
    on_part: np.ndarray  # (N,) bool, True on the moving part

    @property
    def part_index(self) -> np.ndarray:
        """Rows of the moving part's points (N/2,)."""
        return np.flatnonzero(self.on_part)

    def features(self) -> np.ndarray:
        """(N, 4) float32 network input: x, y, z and the part label (1 on the moving part, 0 else)."""
        return np.concatenate([self.points_obj_m, self.on_part[:, None].astype(float)], 1).astype(np.float32)


def _farthest_order(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` farthest-point samples of ``points`` (M, 3), starting at row 0."""
    chosen = np.zeros(k, np.int64)
    d = np.full(len(points), np.inf)
    for i in range(1, k):
        d = np.minimum(d, np.linalg.norm(points - points[chosen[i - 1]], axis=1))
        chosen[i] = int(np.argmax(d))
    return chosen


def articulated_cloud(scene: ArticulatedScene, num_points: int, seed: int, oversample: int = 4) -> ArticulatedCloud:
    """``num_points`` (even) surface points, half on the moving part, half on the rest (the
    :class:`ArticulatedCloud` layout); area-uniform samples from ``derive_seed(seed,
    "arti_cloud", object)`` thinned by farthest-point order."""
    if num_points < 2 or num_points % 2:
        raise ValueError(f"articulated cloud: num_points must be even and >= 2, got {num_points}")
    half = num_points // 2
    static = scene.static_meshes()
    if not static:
        raise ValueError(f"{scene.folder}: no static link mesh to sample the base from")
    rng = make_rng(seed, "arti_cloud", scene.object_id)
    parts = []
    for mesh in (scene.moving_mesh, trimesh.util.concatenate(static)):
        pts, faces = trimesh.sample.sample_surface(mesh, half * oversample, seed=int(rng.integers(2**31)))
        order = _farthest_order(pts, half)
        parts.append((pts[order], mesh.face_normals[faces[order]]))
    points = np.empty((num_points, 3))
    normals = np.empty((num_points, 3))
    points[0::2], points[1::2] = parts[0][0], parts[1][0]
    normals[0::2], normals[1::2] = parts[0][1], parts[1][1]
    on_part = np.zeros(num_points, bool)
    on_part[0::2] = True
    return ArticulatedCloud(points, normals, on_part)


JOINT_TYPES = ("revolute", "prismatic")


def task_condition(interactable: dict) -> np.ndarray:
    """(5,) the articulation condition of an object: one-hot joint type (revolute, prismatic), then
    the target direction (``handle_pull_dir_obj``: where the handle moves as the part opens)."""
    kind = interactable["type"]
    if kind not in JOINT_TYPES:
        raise ValueError(f"interactable joint type {kind!r} is not one of {JOINT_TYPES}")
    u = np.asarray(interactable["handle_pull_dir_obj"], float)
    return np.concatenate([[float(kind == t) for t in JOINT_TYPES], u / np.linalg.norm(u)])


def handle_starts(hand: HandGeometry, handle_world: np.ndarray, pull_dir_world: np.ndarray, n: int,
                  rng: np.random.Generator, distance_m: tuple[float, float], theta_max_rad: float,
                  closed_fraction: float, jitter: float, num_contacts: int) -> dict[str, torch.Tensor]:
    """``n`` starts with the palm facing the handle from outside (see the module docstring)."""
    u = np.asarray(pull_dir_world, float)
    u = u / np.linalg.norm(u)
    approach = tilted_inward(np.repeat(u[None], n, axis=0), rng, -theta_max_rad, theta_max_rad)
    return palm_facing_starts(hand, handle_world, approach, rng, distance_m, closed_fraction, jitter, num_contacts)[0]


def articulated_energy(hand: HandGeometry, scene: ArticulatedScene, n: int, weights: EnergyWeights,
                       cfg: dict[str, Any], seed: int, table: trimesh.Trimesh) -> GraspEnergy:
    """E_arti of ``n`` poses on one articulated object (the module doc): the moving part is the
    object of the contacts and the task wrench, the other links and the table the scene. ``cfg``:
    ``num_targets``, ``torque_scale_m``, ``max_dist_m`` (the articulation block's)."""
    inter = scene.interactable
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
    return GraspEnergy(hand, bank, obj, scene_idx, origin.contiguous(), weights, float(cfg.get("max_dist_m", 1.0)),
                       task_wrenches=(targets[None], float(cfg.get("torque_scale_m", 0.1))))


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
    dev = hand.device
    energy = articulated_energy(hand, scene, n, EnergyWeights.from_config(cfg.get("weights", {})), cfg, seed, table)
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


