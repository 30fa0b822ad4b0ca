"""What a benchmark environment reads of a release: one task and hand's demonstrations, its
split, the physics parameters the filter used and the objects' files in the work folder.

* Rows: ``data/<task>/<hand>/part-*.parquet``; trajectories through
  :func:`dexdata.release.schema.trajectory_frames` (the one reader of the frame layout).
* Splits (:data:`SPLITS`, docs/benchmark.md "Environments"): ``train`` and ``test_seen`` are the
  demonstrations of the release's train-split objects, a demonstration held out to ``test_seen``
  when ``derive_seed(split_seed, "envs.test_seen", demo_id)`` falls in the lowest
  ``test_seen_fraction`` of its range (a per-demonstration draw: adding rows moves no other row);
  ``test_unseen`` is every demonstration of the release's test-split objects.
* Physics (:func:`physics_params`): the release manifest's resolved config, the same keys the
  filter's rules read (``objects.sim``, ``simulate.rollout``, ``simulate.lift``; articulation uses
  the :class:`ArticulationParams` defaults, as ``simulate_articulation`` does), the control rate
  from the rows.
* Files: the work folder the release was built from (:func:`dexdata.view.scene.work_folder`),
  the hand's ``hand_model`` folder, a rigid object's CoACD parts and prepared mesh, an articulated
  object's folder (:func:`dexdata.view.scene.object_meshes`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

from dexdata.errors import ReleaseError
from dexdata.paths import ARTI_OBJECT_DIR, HAND_MODEL_DIR, OBJECT_COACD_DIR
from dexdata.physics import ArticulationParams, LiftParams, RolloutParams, SimParams
from dexdata.release.schema import trajectory_frames
from dexdata.release.verify import format_of, release_manifest
from dexdata.seeding import derive_seed
from dexdata.view.scene import object_meshes, work_folder

TASKS = ("lift", "articulation")
SPLITS = ("train", "test_seen", "test_unseen")
ROW_COLUMNS = ("demo_id", "task", "hand", "object_id", "object_scale_m", "split", "key_frame", "control_hz",
               "base_quat_wxyz_world", "object_pos_world_m", "object_quat_wxyz_world", "lift_height_m", "opening")


def in_split(demo_id: str, release_split: str, split: str, split_seed: int, test_seen_fraction: float) -> bool:
    """Whether a demonstration (its id and the release's ``train`` / ``test`` split of its object)
    belongs to the benchmark split ``split`` (module docstring)."""
    if release_split == "test":
        return split == "test_unseen"
    held_out = derive_seed(split_seed, "envs.test_seen", demo_id) < test_seen_fraction * (1 << 63)
    return split == ("test_seen" if held_out else "train")


def pose_matrix(pos_m, quat_wxyz) -> np.ndarray:
    """(4, 4) from a position [m] and a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    out[:3, 3] = np.asarray(pos_m, np.float64)
    return out


@dataclass(frozen=True)
class Demo:
    """One demonstration of the split: its row's small columns and its frames (T, 6 + A)."""

    row: dict[str, Any]
    frames: np.ndarray

    @property
    def demo_id(self) -> str:
        return str(self.row["demo_id"])

    @property
    def base_pose_world(self) -> np.ndarray:
        return pose_matrix([0.0, 0.0, 0.0], self.row["base_quat_wxyz_world"])

    @property
    def object_pose_world(self) -> np.ndarray:
        return pose_matrix(self.row["object_pos_world_m"], self.row["object_quat_wxyz_world"])


class ReleaseSource:
    """One task and hand of a release, one benchmark split.

    Raises ReleaseError naming the file: not a release, no rows of the task and hand, no rows in
    the split, a missing work folder or hand model."""

    def __init__(self, release: str | Path, task: str, hand: str, split: str, split_seed: int = 0,
                 test_seen_fraction: float = 0.2):
        self.path = Path(release)
        if task not in TASKS:
            raise ValueError(f"task {task!r} is not one of {TASKS}")
        if split not in SPLITS:
            raise ValueError(f"split {split!r} is not one of {SPLITS}")
        if not 0.0 <= test_seen_fraction < 1.0:
            raise ValueError(f"test_seen_fraction {test_seen_fraction} is not in [0, 1)")
        self.task, self.hand, self.split = task, hand, split
        if not self.path.is_dir():
            raise ReleaseError(f"{self.path}: not a dexdata release (no such folder)")
        self.manifest = release_manifest(self.path)
        format_of(self.path)
        files = sorted((self.path / "data" / task / hand).glob("part-*.parquet"))
        if not files:
            have = sorted(f"{p.parent.name}/{p.name}" for p in (self.path / "data").glob("*/*") if p.is_dir())
            raise ReleaseError(f"{self.path / 'data' / task / hand}: the release has no {task} demonstrations of "
                               f"hand {hand!r} (it has task/hand {have or 'none'})")
        table = pa.concat_tables([self._read(f) for f in files])
        rows = table.select(list(ROW_COLUMNS)).to_pylist()
        frames = trajectory_frames(table)
        keep = [i for i, r in enumerate(rows)
                if in_split(r["demo_id"], r["split"], split, split_seed, test_seen_fraction)]
        if not keep:
            raise ReleaseError(f"{self.path / 'data' / task / hand}: no {task} demonstrations of hand {hand!r} in "
                               f"split {split!r} ({len(rows)} rows, release splits "
                               f"{sorted({r['split'] for r in rows})})")
        order = sorted(keep, key=lambda i: rows[i]["demo_id"])
        self.demos = [Demo(rows[i], frames[i]) for i in order]
        self._by_id = {d.demo_id: d for d in self.demos}
        rates = {float(d.row["control_hz"]) for d in self.demos}
        if len(rates) != 1:
            raise ReleaseError(f"{files[0].parent}: mixed control rates {sorted(rates)}")
        self.control_hz = rates.pop()
        self.work = work_folder(self.path, self.manifest)
        if not self.work.is_dir():
            raise ReleaseError(f"{self.path / 'meta/manifest.json'}: the work folder {self.work} the release was built "
                               f"from does not exist (the environments read the hand and object meshes from it)")
        self.hand_model_dir = self.work / HAND_MODEL_DIR.format(hand=hand)
        if not (self.hand_model_dir / "model.json").is_file():
            raise ReleaseError(f"{self.hand_model_dir / 'model.json'}: hand {hand!r} model not found in the release's "
                               f"work folder {self.work}")

    def _read(self, path: Path) -> pa.Table:
        try:
            return pq.read_table(path)
        except (OSError, pa.ArrowInvalid) as exc:
            raise ReleaseError(f"{path}: not a readable Parquet file ({exc})") from exc

    def demo(self, demo_id: str) -> Demo:
        if demo_id not in self._by_id:
            raise ReleaseError(f"{self.path}: no {self.task} demonstration {demo_id!r} of hand {self.hand!r} in split "
                               f"{self.split!r}")
        return self._by_id[demo_id]

    @cached_property
    def config(self) -> dict[str, Any]:
        return self.manifest.get("config") or {}

    def physics_params(self) -> tuple[SimParams, RolloutParams, LiftParams | ArticulationParams]:
        """(simulator, rollout, task verdict) parameters the filter used (module docstring)."""
        cfg = self.config
        sim = SimParams.from_config((cfg.get("objects") or {}).get("sim") or {})
        simulate = cfg.get("simulate") or {}
        rollout = RolloutParams.from_config({**(simulate.get("rollout") or {}), "control_hz": self.control_hz})
        verdict = (LiftParams.from_config(simulate.get("lift") or {}) if self.task == "lift"
                   else ArticulationParams())
        return sim, rollout, verdict

    def coacd_dir(self, object_id: str) -> Path:
        return self.work / OBJECT_COACD_DIR.format(object_id=object_id)

    def articulated_dir(self, object_id: str) -> Path:
        return self.work / ARTI_OBJECT_DIR.format(arti_id=object_id)

    def object_meshes(self, object_id: str):
        """Part name -> trimesh of the object (:func:`dexdata.view.scene.object_meshes`)."""
        meshes, _, _ = object_meshes(self.work, self.task, object_id)
        return meshes
