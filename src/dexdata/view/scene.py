"""What the page draws: the meshes (GLB, written with trimesh) and every frame's poses.

- the hand: one mesh per link (its collision geometry in the link frame, from the hand folder's
  model, ``assets/hands/<hand>/model``), posed at every frame by forward kinematics
  (:class:`dexdata.hands.kinematics.HandKinematics`) of the trajectory's drive targets (read with
  :func:`dexdata.release.schema.trajectory_frames`: format 2.x or 1.x alike): the root is
  ``base_quat_wxyz_world`` times the frame's root pose (docs/motion.md), the joints the actuated values;
- a lift object: ``assets/objects/<id>/prepared/mesh.obj`` (unit radius) times ``object_scale_m`` at
  its start pose; the release stores no per-frame object pose, only the start pose and the final
  rise, so from the key frame on the object is drawn held by the palm (the root link's motion since
  the key frame), which is what an accepted lift did (docs/decisions.md);
- an articulated object: each link of ``assets/articulated/<id>/mobility.urdf`` at the start pose;
  the interactable joint goes from closed at the key frame to the row's final ``opening`` at the
  last frame (linear: the release stores only the end value);
- the table: the plane z = 0 (drawn by the page).

Poses travel as 4x4 row-major matrices (float32, metres) per frame and per part.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh

from dexdata.errors import ReleaseError
from dexdata.hands.folders import load_model_dir
from dexdata.hands.kinematics import HandKinematics
from dexdata.hands.model import link_collision_meshes
from dexdata.motion.euler import euler_xyz_matrix
from dexdata.paths import ARTI_OBJECT_DIR, HAND_MODEL_DIR, OBJECT_PREPARED_DIR
from dexdata.release.schema import trajectory_frames
from dexdata.transforms import axis_angle_to_matrix, make_transform, quat_wxyz_to_matrix
from dexdata.urdf import read_urdf


def work_folder(release_dir: Path, manifest: dict[str, Any]) -> Path:
    """The work folder the release was built from, as its manifest names it: ``config.workdir``,
    relative to the repository that holds ``config.release.root`` (``<root>/<name>/<version>``)."""
    cfg = manifest.get("config") or {}
    workdir = cfg.get("workdir")
    root = (cfg.get("release") or {}).get("root")
    if not workdir or not root:
        raise ReleaseError(f"{release_dir / 'meta/manifest.json'}: config.workdir or config.release.root missing: "
                           f"pass --work <work folder>")
    if Path(workdir).is_absolute():
        return Path(workdir)
    repo = release_dir.resolve()
    for _ in range(len(Path(root).parts) + 2):
        repo = repo.parent
    return repo / workdir


def _glb(meshes: dict[str, trimesh.Trimesh], color: tuple[int, int, int, int]) -> bytes:
    scene = trimesh.Scene()
    for name, mesh in meshes.items():
        m = mesh.copy()
        m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=list(color), metallicFactor=0.0, roughnessFactor=0.7))
        scene.add_geometry(m, node_name=name, geom_name=name)
    return scene.export(file_type="glb")


def _required(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ReleaseError(f"{path}: {what} not found (the viewer reads meshes from the release's work folder)")
    return path


@dataclass
class HandAsset:
    kinematics: HandKinematics
    link_names: list[str]
    glb: bytes


def load_hand_asset(work: Path, hand: str) -> HandAsset:
    model_dir = work / HAND_MODEL_DIR.format(hand=hand)
    _required(model_dir / "model.json", f"hand {hand!r} model")
    try:
        _, model, _ = load_model_dir(model_dir)
    except (OSError, ValueError) as exc:
        raise ReleaseError(f"{model_dir / 'model.json'}: hand {hand!r} cannot be loaded ({exc})") from exc
    kin = HandKinematics(model, dtype=torch.float64)
    meshes = link_collision_meshes(model, kin.link_names, model.source_path)
    return HandAsset(kinematics=kin, link_names=list(meshes), glb=_glb(meshes, (90, 140, 220, 255)))


@dataclass
class ObjectAsset:
    kind: str  # "rigid" | "articulated"
    part_names: list[str]
    glb: bytes
    urdf: Any = None
    interactable: dict | None = None


def object_meshes(work: Path, task: str, object_id: str) -> tuple[dict[str, trimesh.Trimesh], Any, dict | None]:
    """An object's meshes as the release's work folder holds them: part name -> mesh, the parsed
    URDF (articulated) and ``articulation.json``'s ``interactable`` block (articulated), else None.

    Rigid: ``{"object": prepared/mesh.obj}`` in the object frame at unit radius (times the row's
    ``object_scale_m`` in the scene). Articulated: one mesh per link (its collision meshes in the
    link frame, URDF scale applied), by link name. ReleaseError names a missing or unreadable file."""
    if task == "articulation":
        folder = work / ARTI_OBJECT_DIR.format(arti_id=object_id)
        urdf_path = _required(folder / "mobility.urdf", f"articulated object {object_id!r}")
        meta = json.loads(_required(folder / "articulation.json", f"articulated object {object_id!r}").read_text())
        try:
            tree = read_urdf(urdf_path, check_meshes=True)
        except (OSError, ValueError) as exc:
            raise ReleaseError(f"{urdf_path}: cannot be read ({exc})") from exc
        meshes = {}
        for name, link in tree.links.items():
            parts = []
            for g in link.collisions:
                if g.kind != "mesh":
                    continue
                m = trimesh.load(_required(Path(g.mesh_path), "mesh"), force="mesh", process=False)
                m.apply_transform(np.diag([*g.scale, 1.0]))
                m.apply_transform(g.origin_link)
                parts.append(m)
            if parts:
                meshes[name] = trimesh.util.concatenate(parts)
        return meshes, tree, meta.get("interactable")
    mesh_path = _required(work / OBJECT_PREPARED_DIR.format(object_id=object_id) / "mesh.obj",
                          f"object {object_id!r} mesh")
    return {"object": trimesh.load(mesh_path, force="mesh", process=False)}, None, None


def load_object_asset(work: Path, task: str, object_id: str) -> ObjectAsset:
    meshes, tree, interactable = object_meshes(work, task, object_id)
    if task == "articulation":
        return ObjectAsset("articulated", list(meshes), _glb(meshes, (200, 160, 110, 255)), tree, interactable)
    return ObjectAsset("rigid", ["object"], _glb(meshes, (230, 150, 60, 255)))


def hand_frames(asset: HandAsset, trajectory: np.ndarray, base_quat_wxyz_world) -> np.ndarray:
    """(T, L, 4, 4) world poses of the drawn links at every frame of ``trajectory`` (T, 6 + A)."""
    traj = np.asarray(trajectory, np.float64)
    base = quat_wxyz_to_matrix(np.asarray(base_quat_wxyz_world, np.float64))
    rot = base[None] @ euler_xyz_matrix(traj[:, 3:6])
    pos = traj[:, :3] @ base.T
    with torch.no_grad():
        poses = asset.kinematics.link_poses(torch.as_tensor(traj[:, 6:]), torch.as_tensor(pos),
                                            torch.as_tensor(rot)).numpy()
    order = [asset.kinematics.link_names.index(n) for n in asset.link_names]
    return poses[:, order]


def _root_world(trajectory: np.ndarray, base_quat_wxyz_world) -> np.ndarray:
    traj = np.asarray(trajectory, np.float64)
    base = quat_wxyz_to_matrix(np.asarray(base_quat_wxyz_world, np.float64))
    out = np.tile(np.eye(4), (len(traj), 1, 1))
    out[:, :3, :3] = base[None] @ euler_xyz_matrix(traj[:, 3:6])
    out[:, :3, 3] = traj[:, :3] @ base.T
    return out


def object_frames(asset: ObjectAsset, row: dict[str, Any], trajectory: np.ndarray) -> np.ndarray:
    """(T, P, 4, 4) world poses of the object's parts at every frame (module docstring)."""
    start = make_transform(rot=quat_wxyz_to_matrix(np.asarray(row["object_quat_wxyz_world"], np.float64)),
                           pos=np.asarray(row["object_pos_world_m"], np.float64))
    n = len(trajectory)
    key = int(min(max(row["key_frame"], 0), n - 1))
    if asset.kind == "rigid":
        pose = start @ np.diag([row["object_scale_m"]] * 3 + [1.0])
        roots = _root_world(trajectory, row["base_quat_wxyz_world"])
        held = roots @ np.linalg.inv(roots[key])  # the palm's motion since the key frame
        out = np.tile(pose, (n, 1, 1))
        out[key:] = held[key:] @ pose
        return out[:, None]
    tree = asset.urdf
    inter = asset.interactable or {}
    final = float(row.get("opening") or 0.0)
    final = 0.0 if not np.isfinite(final) else final
    sign = float(inter.get("opening_sign", 1))
    closed = float(inter.get("closed", 0.0))
    ramp = np.zeros(n)
    if n - 1 > key:
        ramp[key:] = np.linspace(0.0, 1.0, n - key)
    out = np.zeros((n, len(asset.part_names), 4, 4))
    for t in range(n):
        world = {tree.root_link: start}
        for j in tree.topological_joints():
            q = closed + sign * final * ramp[t] if j.name == inter.get("joint") else 0.0
            if j.type in ("revolute", "continuous"):
                motion = make_transform(rot=axis_angle_to_matrix(j.axis, q))
            elif j.type == "prismatic":
                motion = make_transform(pos=np.asarray(j.axis) * q)
            else:
                motion = np.eye(4)
            world[j.child] = world[j.parent] @ j.origin_parent @ motion
        out[t] = np.stack([world[p] for p in asset.part_names])
    return out


def demo_scene(row: dict[str, Any], meta: dict[str, str], hand: HandAsset, obj: ObjectAsset) -> dict[str, Any]:
    """The JSON the page plays: part names, per-frame 4x4 poses (row-major), key frame, frame rate."""
    traj = trajectory_frames(row).astype(np.float64)  # (N_frames, N_DOF)
    if traj.ndim != 2 or traj.shape[1] != 6 + hand.kinematics.num_actuated:
        raise ReleaseError(f"{row['demo_id']}: trajectory of shape {traj.shape} does not fit hand "
                           f"{row['hand']!r} (6 + {hand.kinematics.num_actuated} values a frame)")
    links = hand_frames(hand, traj, row["base_quat_wxyz_world"])
    parts = object_frames(obj, row, traj)
    info = {k: row[k] for k in ("demo_id", "task", "hand", "object_id", "object_scale_m", "split", "round", "source",
                                "key_frame", "control_hz", "e_task", "lift_height_m", "opening",
                                "num_contact_fingers", "articulation_joint")}
    info = {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in info.items()}
    return {"info": info, "num_frames": int(len(traj)), "key_frame": int(row["key_frame"]),
            "control_hz": float(row["control_hz"]), "hand_links": hand.link_names,
            "hand_poses": np.round(links.reshape(len(traj), -1), 6).tolist(),
            "object_kind": obj.kind, "object_parts": obj.part_names,
            "object_poses": np.round(parts.reshape(len(traj), -1), 6).tolist()}
