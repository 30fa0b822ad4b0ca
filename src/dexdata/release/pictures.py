"""The report's grasp pictures: a grid of rendered key poses (hand + object) per hand, for a sample of
successes (the release's own lift rows) and failures (the seed round's simulated lift trajectories
that the simulator rejected, ``simulate/<hand>/*.parquet`` joined with ``trajectories/<hand>/*.parquet``
of the work folder; a release holds accepted demonstrations only).

Rendered in software with matplotlib (no display, no browser: deterministic bytes, so the report
stays reproducible): the hand's collision meshes posed by forward kinematics
(:class:`dexdata.hands.kinematics.HandKinematics`) at the key pose and the object's prepared mesh
at its start pose, flat-shaded triangles, one panel each; the table is the plane z = 0.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from dexdata.hands.folders import load_model_dir  # noqa: E402
from dexdata.hands.kinematics import HandKinematics  # noqa: E402
from dexdata.hands.model import link_collision_mesh  # noqa: E402
from dexdata.motion.euler import euler_xyz_matrix  # noqa: E402
from dexdata.paths import HAND_MODEL_DIR, OBJECT_PREPARED_DIR  # noqa: E402
from dexdata.transforms import quat_wxyz_to_matrix  # noqa: E402

LIGHT = np.array([0.4, -0.5, 0.8]) / np.linalg.norm([0.4, -0.5, 0.8])
MAX_FACES = 6000  # per panel part: larger meshes are drawn with every k-th face


def _successes(release_dir: Path, hand: str, n: int, rng: np.random.Generator) -> list[dict]:
    files = sorted((release_dir / "data" / "lift" / hand).glob("part-*.parquet"))
    if not files:
        return []
    cols = ["demo_id", "object_id", "object_scale_m", "object_pos_world_m", "object_quat_wxyz_world",
            "key_root_pos_world_m", "key_root_quat_wxyz_world", "key_joint_pos_rad"]
    rows = pq.read_table(files, columns=cols).to_pylist()
    pick = sorted(rng.choice(len(rows), min(n, len(rows)), replace=False).tolist())
    return [{"label": "success", "object_id": r["object_id"], "scale_m": r["object_scale_m"],
             "object_pos": r["object_pos_world_m"], "object_quat": r["object_quat_wxyz_world"],
             "root_pos": r["key_root_pos_world_m"],
             "root_rot": quat_wxyz_to_matrix(np.asarray(r["key_root_quat_wxyz_world"])),
             "q": r["key_joint_pos_rad"]} for r in (rows[i] for i in pick)]


def _failures(workdir: Path, hand: str, n: int, rng: np.random.Generator) -> list[dict]:
    key = ["object_id", "scale_m", "pose_id", "hand", "grasp_id", "task"]
    sims = sorted((workdir / "simulate" / hand).glob("shard-*.parquet"))
    trajs = {p.name: p for p in (workdir / "trajectories" / hand).glob("shard-*.parquet")}
    failed = []
    for s in sims:
        if s.name not in trajs:
            continue
        lab = pq.read_table(s, columns=key + ["success", "failure_reason"]).to_pylist()
        bad = {tuple(r[k] for k in key): r["failure_reason"] for r in lab if not r["success"] and r["task"] == "lift"}
        if not bad:
            continue
        for r in pq.read_table(trajs[s.name]).to_pylist():
            reason = bad.get(tuple(r[k] for k in key))
            if reason is not None:
                f = np.asarray(r["frames"][r["key_frame"]], np.float64)
                base = quat_wxyz_to_matrix(np.asarray(r["base_quat_wxyz_world"], np.float64))
                failed.append({"label": f"failure: {reason}", "object_id": r["object_id"], "scale_m": r["scale_m"],
                               "object_pos": r["object_pos_world_m"], "object_quat": r["object_quat_wxyz_world"],
                               "root_pos": base @ f[:3], "root_rot": base @ euler_xyz_matrix(f[None, 3:6])[0],
                               "q": f[6:]})
    pick = sorted(rng.choice(len(failed), min(n, len(failed)), replace=False).tolist()) if failed else []
    return [failed[i] for i in pick]


def _thin(mesh: trimesh.Trimesh) -> np.ndarray:
    tri = mesh.vertices[mesh.faces]
    step = max(1, len(tri) // MAX_FACES)
    return tri[::step]


def _draw(ax, tris: np.ndarray, rgb: tuple[float, float, float]) -> None:
    if not len(tris):
        return
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    shade = 0.35 + 0.65 * np.abs(normal @ LIGHT)
    colours = np.clip(np.asarray(rgb)[None] * shade[:, None], 0, 1)
    ax.add_collection3d(Poly3DCollection(tris, facecolors=colours, edgecolors="none", linewidths=0))


def _panel(ax, case: dict, kin: HandKinematics, link_meshes: dict, object_mesh: trimesh.Trimesh) -> None:
    with torch.no_grad():
        poses = kin.link_poses(torch.as_tensor(np.asarray(case["q"], np.float64))[None],
                               torch.as_tensor(np.asarray(case["root_pos"], np.float64))[None],
                               torch.as_tensor(np.asarray(case["root_rot"], np.float64))[None])[0].numpy()
    hand_tris = [trimesh.transform_points(t.reshape(-1, 3), poses[kin.link_names.index(name)]).reshape(-1, 3, 3)
                 for name, t in link_meshes.items()]
    pose = np.eye(4)
    pose[:3, :3] = quat_wxyz_to_matrix(np.asarray(case["object_quat"], np.float64)) * float(case["scale_m"])
    pose[:3, 3] = case["object_pos"]
    obj_tris = trimesh.transform_points(_thin(object_mesh).reshape(-1, 3), pose).reshape(-1, 3, 3)
    hand_all = np.concatenate(hand_tris) if hand_tris else np.zeros((0, 3, 3))
    _draw(ax, obj_tris, (0.9, 0.6, 0.25))
    _draw(ax, hand_all, (0.35, 0.55, 0.85))
    pts = np.concatenate([obj_tris.reshape(-1, 3), hand_all.reshape(-1, 3)])
    lo, hi = pts.min(0), pts.max(0)
    mid, span = (lo + hi) / 2, float((hi - lo).max()) / 2 + 1e-3
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(max(mid[2] - span, -0.01), max(mid[2] - span, -0.01) + 2 * span)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-55)
    ax.set_axis_off()
    ax.set_title(f"{case['label']}\n{case['object_id']}", fontsize=7)


def key_pose_grid(release_dir: Path, workdir: Path | None, hands: list[str], per_kind: int = 3,
                  seed: int = 0) -> tuple[str | None, str]:
    """A PNG (base64) of up to ``per_kind`` successes and failures per hand, and a note; ``(None, why)``
    when nothing can be drawn (no work folder, no hand model, no lift rows)."""
    if workdir is None or not (Path(workdir) / "assets").is_dir():
        return None, "no grasp pictures: the work folder's assets/ (hand and object meshes) is not there"
    rng = np.random.default_rng(seed)
    rows = []
    for hand in hands:
        model_dir = Path(workdir) / HAND_MODEL_DIR.format(hand=hand)
        if not (model_dir / "model.json").is_file():
            continue
        cases = _successes(Path(release_dir), hand, per_kind, rng) + _failures(Path(workdir), hand, per_kind, rng)
        if cases:
            rows.append((hand, model_dir, cases))
    if not rows:
        return None, "no grasp pictures: no lift key pose of a hand with a model in the work folder"
    cols = max(len(c) for _, _, c in rows)
    fig = plt.figure(figsize=(2.2 * cols, 2.4 * len(rows)))
    objects: dict[str, trimesh.Trimesh] = {}
    missing = []
    for r, (hand, model_dir, cases) in enumerate(rows):
        _, model, _ = load_model_dir(model_dir)
        kin = HandKinematics(model, dtype=torch.float64)
        link_meshes = {n: _thin(m) for n in kin.link_names if len((m := link_collision_mesh(model, n)).faces)}
        for c, case in enumerate(cases):
            path = Path(workdir) / OBJECT_PREPARED_DIR.format(object_id=case["object_id"]) / "mesh.obj"
            if not path.is_file():
                missing.append(path.relative_to(workdir).as_posix())
                continue
            if case["object_id"] not in objects:
                objects[case["object_id"]] = trimesh.load(path, force="mesh", process=False)
            ax = fig.add_subplot(len(rows), cols, r * cols + c + 1, projection="3d")
            _panel(ax, case, kin, link_meshes, objects[case["object_id"]])
            if c == 0:
                ax.text2D(-0.05, 0.5, hand, transform=ax.transAxes, rotation=90, va="center", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, metadata={"Software": None})
    plt.close(fig)
    note = (f"{sum(len(c) for _, _, c in rows)} key poses of {len(rows)} hand(s): successes are release rows, "
            "failures the seed round's rejected lift trajectories (work folder)")
    if missing:
        note += f"; left out, mesh missing: {', '.join(sorted(set(missing)))}"
    return base64.b64encode(buf.getvalue()).decode(), note
