"""The per-object steps of the asset stage; each reads files and writes one step folder.

Each step writes its folder atomically (a temporary folder renamed into place) with a status
JSON inside: ``status`` is ``ok``, ``rejected`` (this step found the object unusable; ``stage``
and ``reason`` say why) or ``skipped`` (an earlier step rejected it). A rejected object never
stops the run: it ends up in the rejects table.

Steps (one Snakemake rule each, see rules/assets.smk):

- :func:`prepare_object`: load, repair (watertight), normalise (farthest vertex at 1);
- :func:`decompose_object`: CoACD convex parts of the unit mesh (scale-independent, so computed
  once per object and reused by every scale);
- :func:`sample_object_points`: a farthest-point-sampled surface point cloud with normals;
- :func:`dexdata.assets.stable.check_object_poses`: candidate resting poses per scale, each checked
  in physics; in its own module, so that the jobs of the three steps here import no physics
  backend, torch or warp (a job's start: docs/decisions.md "Asset jobs start without torch").
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import trimesh

from dexdata.assets import schema
from dexdata.errors import AssetError
from dexdata.io import atomic_dir, write_json, write_parquet
from dexdata.objects.folders import MESH_FILE, POINTS_FILE, POSES_FILE, load_convex_parts, load_unit_mesh, read_status  # noqa: F401 (re-exported)
from dexdata.objects.repair import decimate_mesh, normalise_mesh, repair_mesh
from dexdata.objects.sources import ObjectSpec, load_source_mesh
from dexdata.paths import STATUS_JSON
from dexdata.seeding import derive_seed, make_rng

def _upstream_rejected(status: dict[str, Any]) -> dict[str, Any] | None:
    if status["status"] == "ok":
        return None
    return {"status": "skipped", "stage": status.get("stage"), "reason": status.get("reason")}


def _finish(tmp: Path, step: str, status: dict[str, Any], t0: float) -> dict[str, Any]:
    status["seconds"] = round(time.perf_counter() - t0, 3)
    write_json(tmp / STATUS_JSON[step], status)
    return status


class Rejected(Exception):
    """Raised inside a step body: this step rejects the object (stage, reason)."""
    def __init__(self, stage: str, reason: str):
        super().__init__(f"{stage}: {reason}")
        self.stage, self.reason = stage, reason


def run_step(step: str, out_dir: str | Path, upstream: list[tuple[Path, str]],
              body: Callable[[Path, dict[str, Any]], dict[str, Any]]) -> dict[str, Any]:
    """The skeleton every step after ``prepare`` shares.

    Reads the upstream status files; writes ``out_dir`` atomically with this step's status: the
    first upstream rejection (``skipped``), a :class:`Rejected` raised by ``body``
    (``rejected``), or ``ok`` with the fields ``body(tmp_dir, upstream_statuses[0])`` returns.
    """
    t0 = time.perf_counter()
    statuses = [read_status(d, name) for d, name in upstream]
    with atomic_dir(out_dir) as tmp:
        status: dict[str, Any] = {"object_id": statuses[0]["object_id"]}
        skipped = next((_upstream_rejected(u) for u in statuses if u["status"] != "ok"), None)
        if skipped:
            status.update(skipped)
        else:
            try:
                status.update(status="ok", **body(tmp, statuses[0]))
            except Rejected as e:
                status.update(status="rejected", stage=e.stage, reason=e.reason)
        return _finish(tmp, step, status, t0)


def _export_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("# dexdata\n" + "\n".join(lines) + "\n")


# -- prepare -----------------------------------------------------------------------------------
def prepare_object(spec: ObjectSpec, repair_cfg: dict[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Load, repair and normalise one object into ``out_dir`` (``mesh.obj`` + ``prepare.json``)."""
    t0 = time.perf_counter()
    with atomic_dir(out_dir) as tmp:
        status: dict[str, Any] = {"object_id": spec.object_id, "spec": spec.as_dict()}
        try:
            raw = load_source_mesh(spec)
            # normalise first, so repair tolerances and the remesh pitch are scale-free
            pre, pre_info = normalise_mesh(raw)
            repaired, report = repair_mesh(
                pre, path=spec.source, remesh_pitch=float(repair_cfg["remesh_pitch"]),
                min_faces=int(repair_cfg["min_faces"]),
                allow_multiple_bodies=bool(repair_cfg.get("allow_multiple_bodies", False)),
            )
            repaired, decimated = decimate_mesh(repaired, int(repair_cfg["max_faces"]))
            report["decimated"] = decimated
            unit, post_info = normalise_mesh(repaired)
        except AssetError as e:
            status.update(status="rejected", stage=e.stage, reason=e.reason)
            return _finish(tmp, "prepared", status, t0)
        _export_obj(unit, tmp / MESH_FILE)
        # unit vertices = (source vertices + offset) * scale, both normalisations together
        s1, s2 = float(pre_info["scale"]), float(post_info["scale"])
        status.update(
            status="ok", repair=report, remeshed=bool(report.get("remeshed", False)),
            original_radius=float(pre_info.get("original_radius", 0.0)),
            normalisation={
                "source_radius": float(pre_info["original_radius"]),
                "source_extent": [float(x) for x in pre_info["original_extent"]],
                "recentre_offset": [float(x) for x in
                                    np.asarray(pre_info["offset"]) + np.asarray(post_info["offset"]) / s1],
                "scale": s1 * s2,
            },
            num_source_files=len(spec.files),
            num_vertices=int(len(unit.vertices)), num_faces=int(len(unit.faces)),
            unit_volume=float(unit.volume), bbox_extent_unit=unit.extents.tolist(),
        )
        return _finish(tmp, "prepared", status, t0)


# -- CoACD ---------------------------------------------------------------------------------------
def decompose_object(prepared_dir: str | Path, coacd_cfg: dict[str, Any], seed: int,
                     out_dir: str | Path) -> dict[str, Any]:
    """CoACD convex decomposition of the unit mesh into ``part_NNN.obj`` files."""
    import coacd

    def body(tmp: Path, upstream: dict[str, Any]) -> dict[str, Any]:
        mesh = load_unit_mesh(prepared_dir)
        coacd.set_log_level("error")
        try:
            parts = coacd.run_coacd(
                coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32)),
                threshold=float(coacd_cfg["threshold"]),
                max_convex_hull=int(coacd_cfg["max_convex_hull"]),
                preprocess_resolution=int(coacd_cfg["preprocess_resolution"]),
                resolution=int(coacd_cfg["resolution"]),
                mcts_iterations=int(coacd_cfg["mcts_iterations"]),
                mcts_nodes=int(coacd_cfg["mcts_nodes"]),
                mcts_max_depth=int(coacd_cfg["mcts_max_depth"]),
                seed=derive_seed(seed, "coacd", upstream["object_id"]) % (2**31 - 1),
            )
        except Exception as e:  # noqa: BLE001 - CoACD raises plain RuntimeErrors
            raise Rejected("coacd", f"CoACD failed: {e}") from e
        if not parts:
            raise Rejected("coacd", "CoACD returned no parts")
        volumes = []
        for i, (verts, faces) in enumerate(parts):
            part = trimesh.Trimesh(np.asarray(verts), np.asarray(faces), process=False)
            volumes.append(float(abs(part.volume)))
            _export_obj(part, tmp / f"part_{i:03d}.obj")
        return {"num_parts": len(parts), "part_volumes_unit": volumes,
                "volume_ratio": float(sum(volumes) / max(mesh.volume, 1e-12))}

    return run_step("coacd", out_dir, [(Path(prepared_dir), "prepared")], body)


# -- point cloud ---------------------------------------------------------------------------------
def farthest_point_sample(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``k`` farthest-point samples of ``points`` (N, 3), first point random."""
    n = len(points)
    if k >= n:
        return np.arange(n)
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = rng.integers(n)
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for i in range(1, k):
        chosen[i] = int(np.argmax(dist))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[i]], axis=1))
    return chosen


def sample_object_points(prepared_dir: str | Path, points_cfg: dict[str, Any], seed: int,
                         out_dir: str | Path) -> dict[str, Any]:
    """``points.npy``: (N, 6) float32 surface points and outward unit normals at unit radius."""
    def body(tmp: Path, upstream: dict[str, Any]) -> dict[str, Any]:
        mesh = load_unit_mesh(prepared_dir)
        n = int(points_cfg["num_points"])
        rng = make_rng(seed, "points", upstream["object_id"])
        dense, face_idx = trimesh.sample.sample_surface(
            mesh, n * int(points_cfg["oversample"]), seed=int(rng.integers(2**31 - 1)))
        keep = farthest_point_sample(dense, n, rng)
        cloud = np.concatenate([dense[keep], mesh.face_normals[face_idx[keep]]], axis=1).astype(np.float32)
        if not np.all(np.isfinite(cloud)):
            raise Rejected("points", "non-finite surface samples")
        np.save(tmp / POINTS_FILE, cloud)
        return {"num_points": int(len(cloud))}

    return run_step("points", out_dir, [(Path(prepared_dir), "prepared")], body)
