"""Small real releases for the tests, built as the pipeline builds one: the hand's model folder
(the hands stage's ``build_hand_model``), object folders under the work folder ``<tmp>/data/work``,
one round dataset (``generate/<hand>/round-0/dataset.parquet``, the generate stage's schema) and
``build_release`` publishing it into ``<tmp>/data/releases`` with the work folder recorded in the
manifest's config (as the default workflow does).

* :func:`hand_model`, :func:`write_objects`, :func:`publish_round`: the shared steps (the viewer's
  test release, ``tests/unit/view/_view_inputs.py``, is these over synthetic trajectories);
* :func:`make_lift_release`: the benchmark environments' release (tests/unit/envs,
  tests/unit/policy, tests/dag/test_benchmark.py; the session fixture ``lift_release`` of
  ``tests/conftest.py`` builds it once): two standing cylinders (radius 22 mm, height 10 cm; a
  train-split and a test-split object id) as prepared meshes (unit radius) and CoACD folders (the
  cylinder is convex: one part), and the scripted lift of ``tests/unit/physics/test_sapien_lift.py``
  (palm vertical facing +y, fingers along +x, thumb up; approach 5 cm, close, lift 0.45 m; 64
  frames) for the train cylinder at its centre and moved 4 mm along x, and for the test cylinder,
  each labelled by the real SAPIEN filter (``dexdata.physics.simulate_lift`` with the config's
  ``objects.sim``, ``simulate.rollout`` and ``simulate.lift``); the release keeps the accepted ones
  with the filter's lift heights.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch
import trimesh

from dexdata.config import REPO_ROOT, load_config
from dexdata.generate import schema as gen_schema
from dexdata.hands.derived import closing_direction
from dexdata.hands.folders import load_model_dir
from dexdata.hands.kinematics import HandKinematics, floating_root_values
from dexdata.hands.stage import build_hand_model
from dexdata.paths import HAND_MODEL_DIR, OBJECT_COACD_DIR, OBJECT_PREPARED_DIR
from dexdata.physics import LiftParams, RolloutParams, SimObject, SimParams, Trajectory, simulate_lift
from dexdata.release.stage import build_release

HAND = "inspire"
ROOT_FRAME = ["x", "y", "z", "a", "b", "c"]
ENERGY_COLUMNS = ("e_fc", "e_dis", "e_sdf", "e_self", "e_joint", "energy")


def hand_model(work: Path, hand: str = HAND, repo_root: Path = REPO_ROOT):
    """Build ``hand``'s model folder in the work folder: (model dir, HandModel, model info, registry entry)."""
    entry = load_config()["hands"]["registry"][hand]
    model_dir = work / HAND_MODEL_DIR.format(hand=hand)
    build_hand_model(hand, entry, repo_root, model_dir)
    _, model, info = load_model_dir(model_dir)
    return model_dir, model, info, entry


def write_objects(work: Path, meshes: dict[str, trimesh.Trimesh], splits: dict[str, str], coacd: bool = False) -> None:
    """Each object's prepared mesh (and, with ``coacd``, the same mesh as its one convex part) and
    the objects index with the splits."""
    for object_id, mesh in meshes.items():
        dirs = (OBJECT_PREPARED_DIR, OBJECT_COACD_DIR) if coacd else (OBJECT_PREPARED_DIR,)
        for d in dirs:
            (work / d.format(object_id=object_id)).mkdir(parents=True, exist_ok=True)
        mesh.export(work / OBJECT_PREPARED_DIR.format(object_id=object_id) / "mesh.obj")
        if coacd:
            mesh.export(work / OBJECT_COACD_DIR.format(object_id=object_id) / "part_000.obj")
    pq.write_table(pa.table({"object_id": list(splits), "split": list(splits.values())}),
                   work / "assets" / "objects.parquet")


def publish_round(tmp_path: Path, work: Path, joints: list[str], traj: np.ndarray, key_frames: list[int],
                  columns: dict[str, list], release: tuple[str, str], licence: str, rollouts: int,
                  config: dict[str, Any] | None = None,
                  summary: dict[str, float] | None = None) -> tuple[Path, list[str]]:
    """Write the round dataset of ``traj`` (N, T, 6 + A) float32 and publish it: the release folder
    and the rows' demonstration ids (without the task prefix).

    ``columns``: the rows' ``object_id``, ``scale_m``, ``object_pos_world_m``, ``lift_height_m``,
    ``num_contact_fingers``, ``grasp_id`` and the energy terms where they are not zero; the root
    pose and joints of the key frame, the frames and the bookkeeping columns are filled here.
    ``config``: keys of the resolved config to record in the manifest beside seed, device,
    workdir and release; ``summary``: the round summary's statistics (h_*, success_rate)."""
    n, num_frames = traj.shape[:2]
    key = np.asarray(key_frames)
    cols = {
        "object_id": columns["object_id"], "scale_m": columns["scale_m"], "pose_id": [0] * n, "scene": ["table"] * n,
        "hand": [HAND] * n, "grasp_id": columns.get("grasp_id", list(range(n))),
        "object_pos_world_m": columns["object_pos_world_m"], "object_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
        "root_pos_world_m": traj[np.arange(n), key, :3].tolist(), "root_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
        "joint_pos_rad": traj[np.arange(n), key, 6:].tolist(), "contact_ids": [[0, 1]] * n,
        **{k: columns.get(k, [0.0] * n) for k in ENERGY_COLUMNS},
        "round": [0] * n, "source": ["seed"] * n, "point_index": list(range(n)),
        "frames": traj.tolist(), "key_frame": list(key_frames), "base_quat_wxyz_world": [[1.0, 0.0, 0.0, 0.0]] * n,
        "control_hz": [25.0] * n, "lift_height_m": columns["lift_height_m"],
        "num_contact_fingers": columns["num_contact_fingers"],
    }
    cols["demo_id"] = gen_schema.demo_ids(cols)
    schema = gen_schema.dataset_schema(HAND, joints, [*ROOT_FRAME, *joints], num_frames)
    dataset = work / "generate" / HAND / "round-0" / "dataset.parquet"
    dataset.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pydict(cols, schema=schema), dataset)
    stats = {"success_rate": 1.0, "h_mean": 1.0, "h_std": 0.1, "h_mean_100": 0.5, "h_std_100": 0.1, **(summary or {})}
    summary_path = work / "generate" / "summary.json"
    summary_path.write_text(json.dumps({"rounds": [
        {"hand": HAND, "round": 0, "size": n, "new": n, "proposals": 0, "proposals_kept": 0, "rollouts": rollouts,
         **stats}]}))
    name, version = release
    manifest_config = {"seed": 0, "device": "cpu", "workdir": "data/work", **(config or {}),
                       "release": {"name": name, "version": version, "root": "data/releases"}}
    build_release(name, version, tmp_path / "data" / "releases", [dataset], [], work / "assets" / "objects.parquet",
                  0.5, work, summary_path, manifest_config, {HAND: licence}, tmp_path / "receipt.json",
                  rows_per_group=4)
    return tmp_path / "data" / "releases" / name / version, cols["demo_id"]


# -- the benchmark environments' lift release ------------------------------------------------------

LIFT_OBJECTS = {"proc-cylinder-0000": "train", "proc-cylinder-0001": "test"}
RADIUS_M, HEIGHT_M = 0.022, 0.10
SCALE_M = float(np.hypot(RADIUS_M, HEIGHT_M / 2))  # the cylinder's bounding radius: unit-radius mesh times this
ROOT_ROT_WORLD = np.stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], axis=1)
GRASP_AXIS_ROOT_M = np.array([0.0, 0.105, 0.042])
LIFT_M = 0.45
LIFT_RELEASE = ("env-release", "0.1.0")
# (object, x shift [m]) of each demonstration
DEMOS = [("proc-cylinder-0000", 0.0), ("proc-cylinder-0000", 0.004), ("proc-cylinder-0001", 0.0)]


def unit_cylinder() -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(radius=RADIUS_M, height=HEIGHT_M, sections=24)
    return trimesh.Trimesh(mesh.vertices / SCALE_M, mesh.faces, process=False)


def _root(pos_world_m) -> np.ndarray:
    pos = torch.as_tensor(np.asarray(pos_world_m, np.float64))[None]
    return floating_root_values(pos, torch.as_tensor(ROOT_ROT_WORLD)[None])[0].numpy()


def scripted_lift(centre_world_m: np.ndarray, open_q: np.ndarray, closed_q: np.ndarray) -> tuple[np.ndarray, int]:
    """(64, 6 + A) frames and the key frame of the scripted lift of a cylinder centred at ``centre_world_m``."""
    normal = ROOT_ROT_WORLD[:, 2]
    key = centre_world_m - ROOT_ROT_WORLD @ GRASP_AXIS_ROOT_M
    frames = [np.concatenate([_root(key - (1 - i / 15) * 0.05 * normal), open_q]) for i in range(16)]
    frames += [np.concatenate([_root(key), open_q + (i + 1) / 16 * (closed_q - open_q)]) for i in range(16)]
    key_frame = len(frames) - 1
    frames += [np.concatenate([_root(key + [0.0, 0.0, (i + 1) / 32 * LIFT_M]), closed_q]) for i in range(32)]
    return np.asarray(frames, np.float32), key_frame


def make_lift_release(tmp_path: Path) -> dict:
    """The lift release (module docstring): the release folder, its work folder, the filter's
    results per demo id, every demonstration's label and the hand's open and closed joint values."""
    work = tmp_path / "data" / "work"
    cfg = load_config()
    model_dir, model, _, entry = hand_model(work)
    kin = HandKinematics(model, dtype=torch.float64)
    lo, hi = (t.numpy() for t in kin.joint_limits())
    direction = closing_direction(kin).numpy()
    open_q = np.clip(np.zeros(kin.num_actuated), lo, hi)
    closed_q = np.where(direction < 0, lo, np.where(direction > 0, hi, open_q))
    write_objects(work, {o: unit_cylinder() for o in LIFT_OBJECTS}, LIFT_OBJECTS, coacd=True)
    sim_cfg, simulate = cfg["objects"]["sim"], cfg["simulate"]
    trajs, objs, centres = [], [], []
    for object_id, dx in DEMOS:
        centre = np.array([dx, 0.0, HEIGHT_M / 2])
        frames, key_frame = scripted_lift(centre, open_q, closed_q)
        trajs.append(Trajectory(frames, key_frame))
        objs.append(SimObject.from_coacd_dir(work / OBJECT_COACD_DIR.format(object_id=object_id), SCALE_M, centre,
                                             [1.0, 0.0, 0.0, 0.0]))
        centres.append(centre)
    results = simulate_lift(model_dir, trajs, objs, LiftParams.from_config(simulate["lift"]),
                            RolloutParams.from_config({**simulate["rollout"], "control_hz": 25.0}),
                            SimParams.from_config(sim_cfg))
    keep = [i for i, r in enumerate(results) if r.success]
    n = len(keep)
    columns = {"object_id": [DEMOS[i][0] for i in keep], "scale_m": [SCALE_M] * n, "grasp_id": keep,
               "object_pos_world_m": [centres[i].tolist() for i in keep],
               "lift_height_m": [results[i].lift_height_m for i in keep],
               "num_contact_fingers": [results[i].num_contact_fingers for i in keep]}
    config = {"objects": {"sources": [], "sim": sim_cfg},
              "simulate": {k: simulate[k] for k in ("backend", "lift", "rollout")}}
    release, demo_ids = publish_round(tmp_path, work, list(model.actuated), np.stack([trajs[i].frames for i in keep]),
                            [trajs[i].key_frame for i in keep], columns, LIFT_RELEASE, entry["license"], len(DEMOS),
                            config, {"success_rate": n / len(DEMOS)})
    by_id = {f"lift/{d}": results[i] for d, i in zip(demo_ids, keep)}
    return {"release": release, "work": work, "results": by_id, "labels": [r.success for r in results],
            "open_q": open_q, "closed_q": closed_q}
