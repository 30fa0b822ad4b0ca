"""Closed-loop policy evaluation throughput: episodes/s of the benchmark's evaluation backends
(sapien, mujoco, mjwarp) at given episode counts N (docs/benchmark.md, "Evaluation backends").

    python benchmarks/policy_eval_throughput.py data/agreement-study --hand inspire --episodes 8 64 256
    python benchmarks/policy_eval_throughput.py data/agreement-study --hand inspire --episodes 2 \\
        --backends mujoco mjwarp --device cpu --frames 4

Episodes: the label agreement study's lift trajectories of the hand (``items.json``,
``frames.npz``, its ``hands/<hand>/model`` and ``objects/<id>/coacd`` folders), those SAPIEN
labelled successful, in study order (cycled when N is larger): each episode starts from its
trajectory's scene (object at its start pose, hand at frame 0, its base frame) and runs its
frames plus the filter's hold (13 at 25 Hz); ``--frames F`` keeps the first F control steps.

The loop is the benchmark's (:func:`dexdata.policy.batched.run_batch`): every step the single-view
cloud of each episode (the environments' camera, :class:`dexdata.envs.camera.ObjectCamera`, on the
object's CoACD parts: the study has no prepared meshes; the hand's link meshes occluding it, posed
by each engine's link frames, as the environments' cloud: ``--no-hand-occlusion`` for the object
alone), one batched forward of a BC w. PointNet
of the paper's sizes (random weights: the cost of a policy, not its skill) and ACT's ensembling;
the actions executed are the trajectory's frames (so the physics is a real lift and the success
column can be read against the study's labels). mujoco and mjwarp run the N episodes as one
batch (:func:`dexdata.physics.episodes.episode_batch`); sapien runs them one after another (the
environments' physics, :class:`dexdata.physics.sapien.episode.SteppedRollout`, one episode at a
time as ``--backend sapien`` evaluates). Seconds are split into physics, camera and policy. A
backend whose engine is not installed is reported and skipped. The first mjwarp batch of a run
also compiles or loads its kernels (reported apart: ``first s``).

Runs with python3.12, torch, numpy, scipy, warp, mujoco, mujoco_warp, trimesh, PyYAML (the GPU
machine's ``sim`` set of environments/offline.py): ``pyarrow``, ``lxml`` and ``coacd`` are stubbed
when missing (``mjwarp_throughput.stub_missing``), and when ``dexdata.envs`` cannot be imported
(no ManiSkill) the package is entered without its ``__init__`` (which registers the ManiSkill
environments; only its camera module is used here). No snakemake, no sapien needed (sapien rows
need it). The hand model folder resolves its description as every GPU script does
(``dexdata.hands.folders.load_model_dir``: the ``package://`` path of ``model.json``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mjwarp_throughput import STUBBED  # noqa: E402  (stubs pyarrow, lxml, coacd when missing)


def envs_without_registration() -> bool:
    """When ``dexdata.envs`` cannot be imported (no ManiSkill or gymnasium: its ``__init__``
    registers the ManiSkill environments), make it a bare package: its modules importable, its
    ``__init__`` not run; whether it did."""
    try:
        import dexdata.envs  # noqa: F401
        return False
    except ImportError:
        import dexdata

    pkg = types.ModuleType("dexdata.envs")
    pkg.__path__ = [str(Path(dexdata.__file__).parent / "envs")]
    sys.modules["dexdata.envs"] = pkg
    dexdata.envs = pkg
    return True


BARE_ENVS = envs_without_registration()

import numpy as np  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402

from dexdata.envs.camera import ObjectCamera, hand_link_meshes  # noqa: E402
from dexdata.hands.folders import load_model_dir  # noqa: E402
from dexdata.machine import describe  # noqa: E402
from dexdata.physics import LiftParams, RolloutParams, SimObject, SimParams  # noqa: E402
from dexdata.physics.episodes import check_eval_backend, episode_batch  # noqa: E402
from dexdata.physics.tasks import hold_frames  # noqa: E402
from dexdata.policy.batched import make_verdict, run_batch  # noqa: E402
from dexdata.policy.nets import PolicySpec, build_policy  # noqa: E402
from dexdata.transforms import quat_wxyz_to_matrix  # noqa: E402

CONTROL_HZ = 25.0


class ReplayWithForward:
    """A policy's cost, a trajectory's actions: every step one batched forward of ``net`` on the
    observations (on ``device``), then the next H frames of each episode's trajectory."""

    def __init__(self, spec: PolicySpec, frames: list[np.ndarray], device: str):
        self.spec, self.frames, self.device, self.t = spec, frames, device, 0
        torch.manual_seed(0)
        self.net = build_policy(spec).to(device).eval()

    def chunk(self, points, centroid, qpos):
        with torch.no_grad():
            state = torch.cat([qpos, centroid], -1).to(self.device)
            self.net.act(points.to(self.device), state).cpu()  # the forward's cost; its output is not used
        idx = [np.minimum(self.t + np.arange(self.spec.horizon), len(f) - 1) for f in self.frames]
        self.t += 1
        return torch.from_numpy(np.stack([f[i] for f, i in zip(self.frames, idx)]))


class SapienOne:
    """One SAPIEN episode (the environments' physics) in the batched interface (N = 1)."""

    def __init__(self, simulator, obj, first_frame, base, key_frame, horizon):
        from dexdata.physics.sapien.episode import SteppedRollout  # noqa: PLC0415 (sapien rows only)

        self.r, self.horizon, self.finger_of, self.num_episodes = (
            SteppedRollout(simulator, obj, first_frame, base, key_frame), horizon, simulator.finger_of, 1)

    def done(self):
        return np.array([self.r.failed or self.r.frames >= self.horizon])

    def frames(self):
        return np.array([self.r.frames])

    def step(self, actions):
        if not self.done()[0]:
            self.r.step(np.asarray(actions)[0])

    def hand_qpos(self):
        return self.r.hand_qpos()[None]

    def part_poses_world(self):
        return [self.r.part_poses_world()]

    def hand_link_poses_world(self):
        return [self.r.hand_link_poses_world()]

    def observations(self):
        return [self.r.observation()]


def study_episodes(study: Path, hand: str, n: int, frames: int | None):
    """(scenes: dicts of obj, first_frame, base, key_frame, horizon, frames, camera parts, label) x n."""
    items = json.loads((study / "items.json").read_text())
    z = np.load(study / "frames.npz")
    index, all_frames = z[f"index_{hand}"], z[f"frames_{hand}"]
    hold = hold_frames(LiftParams(), CONTROL_HZ)
    picked = [(int(i), k) for k, i in enumerate(index) if items[int(i)]["sapien_success"]]
    if not picked:
        raise SystemExit(f"{study}: no SAPIEN-successful {hand} items")
    meshes: dict[str, list] = {}
    out = []
    for j in range(n):
        i, k = picked[j % len(picked)]
        it = items[i]
        coacd = study / "objects" / it["object_id"] / "coacd"
        obj = SimObject.from_coacd_dir(coacd, it["scale_m"], it["object_pos_world_m"], it["object_quat_wxyz_world"])
        if it["object_id"] not in meshes:
            meshes[it["object_id"]] = [trimesh.load(p, force="mesh", process=False)
                                       for p in sorted(coacd.glob("part_*.obj"))]
        parts = trimesh.util.concatenate(meshes[it["object_id"]])
        f = np.asarray(all_frames[k], np.float64)
        targets = np.concatenate([f, np.repeat(f[-1:], hold, 0)])
        horizon = len(targets) if frames is None else min(frames, len(targets))
        base = np.eye(4)
        base[:3, :3] = quat_wxyz_to_matrix(np.asarray(it["base_quat_wxyz_world"], np.float64))
        key = int(it["key_frame"])
        out.append({"obj": obj, "first_frame": f[0], "base": base, "key_frame": key if key < horizon else None,
                    "horizon": horizon, "frames": targets, "label": bool(it["sapien_success"]),
                    "camera": (it["object_id"], float(it["scale_m"]),
                               np.asarray(parts.vertices, np.float64), np.asarray(parts.faces))})
    return out


def cameras_of(eps, kernel_cache, occluders=None):
    cams: dict[tuple, ObjectCamera] = {}
    for e in eps:
        oid, scale, verts, faces = e["camera"]
        if (oid, scale) not in cams:
            cams[(oid, scale)] = ObjectCamera({"object": (verts * scale, faces)}, None, kernel_cache, occluders)
    return [cams[e["camera"][:2]] for e in eps]


def run(backend: str, eps, model_dir: Path, args, policy_device: str) -> dict:
    sim, rollout = SimParams(), RolloutParams(control_hz=CONTROL_HZ)
    n = len(eps)
    spec = PolicySpec(kind="bc_pointnet", num_dof=len(eps[0]["first_frame"]), horizon=50,
                      num_points=args.num_points, global_points=args.global_points)
    policy = ReplayWithForward(spec, [e["frames"] for e in eps], policy_device)
    occluders = None if args.no_hand_occlusion else hand_link_meshes(load_model_dir(model_dir)[1], model_dir)
    cams = cameras_of(eps, args.kernel_cache, occluders)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if backend == "sapien":
        from dexdata.physics.sapien.rollout import TrajectorySimulator  # noqa: PLC0415 (sapien rows only)

        simulator = TrajectorySimulator(model_dir, rollout, sim)
        rows = []
        for i, e in enumerate(eps):
            one = ReplayWithForward(spec, [e["frames"]], policy_device)
            one.net = policy.net
            batch = SapienOne(simulator, e["obj"], e["first_frame"], e["base"], e["key_frame"], e["horizon"])
            rows += run_batch(one, batch, [cams[i]], make_verdict("lift", LiftParams(), simulator.finger_of), 0.01,
                              timings)
        made = 0.0
    else:
        # mjwarp: one batched-field dimension for every N of the run (MuJoCo Warp bakes it into its kernels)
        opts = ({"device": args.device, "kernel_cache": args.kernel_cache, "batch": args.batch or max(args.episodes)}
                if backend == "mjwarp" else {})
        batch = episode_batch(backend, model_dir, rollout, sim, None, [e["obj"] for e in eps],
                              [e["first_frame"] for e in eps], [e["base"] for e in eps],
                              [e["key_frame"] for e in eps], [e["horizon"] for e in eps], **opts)
        made = time.perf_counter() - t0
        rows = run_batch(policy, batch, cams, make_verdict("lift", LiftParams(), batch.finger_of), 0.01, timings)
    wall = time.perf_counter() - t0
    steps = sum(r["steps"] for r in rows)
    ok = sum(r["success"] for r in rows)
    return {"backend": backend, "episodes": n, "wall_s": wall, "setup_s": made, "episodes_per_s": n / wall,
            "steps": steps, **{f"{k}_s": v for k, v in timings.items()}, "successes": ok,
            "per_episode": [r["failure_reason"] for r in rows],
            "reasons": {r["failure_reason"]: sum(x["failure_reason"] == r["failure_reason"] for x in rows)
                        for r in rows}}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("study", type=Path, help="the label agreement study folder (data/agreement-study)")
    p.add_argument("--hand", default="inspire")
    p.add_argument("--episodes", type=int, nargs="+", default=[8, 64, 256])
    p.add_argument("--backends", nargs="+", default=["sapien", "mujoco", "mjwarp"])
    p.add_argument("--frames", type=int, default=None,
                   help="control steps per episode (default: the trajectory + hold)")
    p.add_argument("--device", default=None, help="mjwarp's warp device (default: cuda if warp sees one)")
    p.add_argument("--max-cpu-episodes", type=int, default=16,
                   help="sapien and mujoco rows run at most this many episodes (a larger N runs this many: they "
                        "scale linearly)")
    p.add_argument("--batch", type=int, default=None,
                   help="mjwarp's batched-field dimension (default: the largest N; the same as an earlier "
                        "mjwarp_throughput.py --worlds maximum reuses its compiled kernels)")
    p.add_argument("--num-points", type=int, default=512)
    p.add_argument("--global-points", type=int, default=256)
    p.add_argument("--kernel-cache", type=Path, default=None)
    p.add_argument("--no-hand-occlusion", action="store_true",
                   help="the camera sees the object alone (the MuJoCo backends' cloud before the hand occluded it)")
    p.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = p.parse_args()
    cuda = torch.cuda.is_available()
    policy_device = "cuda" if cuda else "cpu"
    print(f"machine: {describe('cuda' if cuda else 'cpu')}; stubbed: {STUBBED or 'none'}; "
          f"dexdata.envs without __init__: {BARE_ENVS}; policy on {policy_device}")
    print(f"hand {args.hand}; study {args.study}; frames {args.frames or 'trajectory + hold'}; "
          f"BC w. PointNet (3, 64, 128, 1024, 256), {args.num_points} points, pooled over {args.global_points}; "
          f"hand occlusion {'off' if args.no_hand_occlusion else 'on'}")
    print("| backend | episodes | wall s | setup s | episodes/s | physics s | camera s | policy s | successes | "
          "reasons |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|", flush=True)
    model_dir = args.study / "hands" / args.hand / "model"
    out = []
    for backend in args.backends:
        try:
            check_eval_backend(backend)
            if backend == "sapien" and importlib.util.find_spec("sapien") is None:
                raise ImportError("sapien is not installed")
        except ImportError as e:
            print(f"| {backend} | - | - | - | - | - | - | - | - | not run: {e} |", flush=True)
            continue
        if backend == "mjwarp":  # compile or load the kernels (the batch dimension of the run), untimed
            t0 = time.perf_counter()
            run(backend, study_episodes(args.study, args.hand, 1, 2), model_dir, args, policy_device)
            print(f"| mjwarp | warm-up: 1 episode x 2 steps, kernels compiled or loaded | "
                  f"{time.perf_counter() - t0:.1f} | | | | | | | |", flush=True)
        cpu_counts = sorted({min(n, args.max_cpu_episodes) for n in args.episodes})
        counts = args.episodes if backend == "mjwarp" else cpu_counts
        for n in counts:
            eps = study_episodes(args.study, args.hand, n, args.frames)
            r = run(backend, eps, model_dir, args, policy_device)
            out.append(r)
            print(f"| {backend} | {n} | {r['wall_s']:.1f} | {r['setup_s']:.1f} | {r['episodes_per_s']:.3f} | "
                  f"{r['physics_s']:.1f} | {r['camera_s']:.1f} | {r['policy_s']:.1f} | {r['successes']}/{n} | "
                  f"{r['reasons']} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
