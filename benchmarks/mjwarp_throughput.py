"""The mjwarp backend's throughput: lift rollouts/s and grasp tests/s over world counts.

    python benchmarks/mjwarp_throughput.py --hand-dir data/work/assets/hands/inspire --worlds 256 1024 4096 16384
    python benchmarks/mjwarp_throughput.py --hand-dir ... --device cpu --worlds 2 --frames 8 --no-grasp

A world count N is one ``MjwarpBackend`` call of N items (``worlds_per_call`` = N; the first call
of each N compiles or loads the kernels and is not timed). Lift: the scripted 64-frame Inspire lift of the tests
(approach, close, lift a 22 mm cylinder 0.45 m; a good lift on the Inspire hand) plus the task's
hold (13 frames); no early stop. Grasp test: the fixed-base hand half closed and
a 3 cm sphere at its fingertips' centroid, settle and six directions (7 x N / 6 worlds of trials
per N / 6 grasps: a grasp test is 6 worlds). The scripted poses are not tuned per hand: the table
reports what the worlds did (labels, overflows) so a number measured with few contacts is visible.
Prints the machine.

Runs with python3.12, torch, numpy, scipy, warp, mujoco, mujoco_warp and trimesh: dexdata's
imports of ``pyarrow`` (dexdata.io), ``lxml`` (dexdata.hands.sim_urdf) and ``coacd``
(dexdata.objects.articulated) are not used here, and are replaced by stubs that raise on use
when missing (:func:`stub_missing`).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
import types
from pathlib import Path


def stub_missing(names=("pyarrow", "pyarrow.parquet", "lxml", "lxml.etree", "coacd")) -> list[str]:
    """Register an empty module for each of ``names`` that is not installed (an attribute of one
    raises ImportError on use); the stubbed names."""
    stubbed = []
    for name in names:
        parent = name.split(".")[0]
        if name in sys.modules or (parent not in sys.modules and importlib.util.find_spec(parent) is not None):
            continue
        mod = types.ModuleType(name)

        def missing(attr, _name=name):
            if attr.startswith("__"):
                raise AttributeError(attr)
            raise ImportError(f"{_name} is not installed (stubbed by benchmarks/mjwarp_throughput.py)")

        mod.__getattr__ = missing
        sys.modules[name] = mod
        if "." in name:
            setattr(sys.modules[parent], name.split(".", 1)[1], mod)
        stubbed.append(name)
    return stubbed


STUBBED = stub_missing()

import numpy as np  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402

from dexdata.hands.derived import closing_direction  # noqa: E402
from dexdata.hands.kinematics import floating_root_values  # noqa: E402
from dexdata.machine import describe  # noqa: E402
from dexdata.physics import LiftParams, RolloutParams, SimParams, SimTestParams, floating_hand  # noqa: E402
from dexdata.physics.cache import hand_model  # noqa: E402
from dexdata.physics.mjwarp import MjwarpBackend  # noqa: E402
from dexdata.physics.tasks import lift_targets, lift_verdict  # noqa: E402
from dexdata.physics.types import GraspTestItem, LiftItem, SimObject  # noqa: E402

RADIUS_M, HEIGHT_M = 0.03, 0.10


# the scripted Inspire lift of tests/unit/physics/test_sapien_lift.py (its docstring: how it was found)
ROOT_ROT_WORLD = np.stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], axis=1)
GRASP_AXIS_ROOT_M = np.array([0.0, 0.105, 0.042])
LIFT_M = 0.45


def lift_items(model_dir: Path, n: int, frames: int = 64) -> tuple[list[LiftItem], object]:
    """``n`` copies of the scripted lift (16 frames approach, 16 close, 32 lift a 22 mm cylinder,
    then the hold; ``frames`` < 64 keeps the first frames): tuned on the Inspire hand (a good
    lift there), the same motion for another hand (labels reported, not tuned)."""
    info = floating_hand(model_dir)
    _, _, kin = hand_model(model_dir, model_dir / "sim_floating.urdf")
    lo, hi = (t.numpy() for t in kin.joint_limits())
    d = closing_direction(kin).numpy()
    open_q = np.clip(np.zeros(kin.num_actuated), lo, hi)
    closed_q = np.where(d < 0, lo, np.where(d > 0, hi, open_q))
    cyl = trimesh.creation.cylinder(radius=0.022, height=HEIGHT_M, sections=24)
    obj = SimObject.from_pos_quat([cyl.vertices], [0.0, 0.0, HEIGHT_M / 2], [1.0, 0.0, 0.0, 0.0], "cylinder")
    normal = ROOT_ROT_WORLD[:, 2]
    key = obj.pose_world[:3, 3] - ROOT_ROT_WORLD @ GRASP_AXIS_ROOT_M

    def root(pos):
        return floating_root_values(torch.as_tensor(pos[None]), torch.as_tensor(ROOT_ROT_WORLD)[None])[0].numpy()

    rows = [np.concatenate([root(key - (1 - i / 15) * 0.05 * normal), open_q]) for i in range(16)]
    rows += [np.concatenate([root(key), open_q + (i + 1) / 16 * (closed_q - open_q)]) for i in range(16)]
    rows += [np.concatenate([root(key + [0.0, 0.0, (i + 1) / 32 * LIFT_M]), closed_q]) for i in range(32)]
    rows = rows[:frames]
    targets = lift_targets(np.asarray(rows), LiftParams(), RolloutParams().control_hz)
    return [LiftItem(targets, obj, min(31, len(rows) - 1), None, None) for _ in range(n)], info


def grasp_items(model_dir: Path, n: int) -> list[GraspTestItem]:
    """``n`` copies of the half-closed hand around a sphere at its fingertips' centroid."""
    spec, model, kin = hand_model(model_dir, model_dir / "sim.urdf")
    lo, hi = (t.numpy() for t in kin.joint_limits())
    q = 0.5 * (lo + hi)
    pos, _ = kin.forward(torch.as_tensor(q[None]))
    names = list(kin.link_names)
    tips = [pos[0, names.index(t)].numpy() for t in spec.fingertips if t in names]
    center = np.mean(tips, axis=0) if tips else np.zeros(3)
    obj = np.eye(4)
    obj[:3, 3] = center
    sphere = [np.asarray(trimesh.creation.icosphere(subdivisions=2, radius=RADIUS_M).vertices)]
    return [GraspTestItem(np.eye(4), q, obj, sphere, ("sphere", RADIUS_M)) for _ in range(n)]


def time_call(run) -> tuple[float, float, list]:
    """(seconds of the first call: kernels compiled or loaded, seconds of the second, its results)."""
    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = run()
    return first, time.perf_counter() - t0, out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--hand-dir", type=Path, required=True, help="a hand's assets folder (its model/ sub-folder)")
    p.add_argument("--worlds", type=int, nargs="+", default=[256, 1024, 4096, 16384])
    p.add_argument("--frames", type=int, default=64, help="scripted lift frames (the hold is added)")
    p.add_argument("--device", default=None, help="warp device (default: cuda if warp sees one)")
    p.add_argument("--naconmax-per-world", type=int, default=96)
    p.add_argument("--njmax-per-world", type=int, default=512)
    p.add_argument("--kernel-cache", type=Path, default=None)
    p.add_argument("--no-grasp", action="store_true", help="time the lift rollouts only")
    args = p.parse_args()
    model_dir = args.hand_dir / "model"
    sim, rollout = SimParams(), RolloutParams(stop_when_decided=False)
    print(f"machine: {describe(args.device or 'cuda')}; stubbed: {STUBBED or 'none'}")
    print(f"hand {args.hand_dir.name}; lift {args.frames} frames + hold; naconmax/njmax per world "
          f"{args.naconmax_per_world}/{args.njmax_per_world}")
    print("| worlds | lift s (first call) | lift rollouts/s | lift labels | grasp s (first call) | grasp tests/s | "
          "grasps holding all 6 |")
    print("|---:|---:|---:|---|---:|---:|---:|", flush=True)
    # one backend, its batched fields sized for the largest count: MuJoCo Warp compiles its kernels
    # for that batch once (a count below it steps only its worlds); the first call of the first
    # count compiles or loads them and is not timed, later counts are timed on their one call
    backend = MjwarpBackend(device=args.device, worlds_per_call=max(args.worlds),
                            naconmax_per_world=args.naconmax_per_world, njmax_per_world=args.njmax_per_world,
                            overflow_retries=0, kernel_cache=args.kernel_cache)
    warm = False

    def timed(run):
        if warm:
            t0 = time.perf_counter()
            out = run()
            return float("nan"), time.perf_counter() - t0, out
        return time_call(run)

    for n in args.worlds:
        items, info = lift_items(model_dir, n, args.frames)
        lift_first, lift_s, obs = timed(lambda: backend.lift_rollouts(model_dir, items, rollout, sim))
        reasons: dict[str, int] = {}
        for o in obs:
            r = "overflow" if o.unstable and o.unstable.startswith("mjwarp buffer overflow") else \
                lift_verdict(o, LiftParams(), info.finger_of)[1]
            reasons[r] = reasons.get(r, 0) + 1
        grasp = "| - | - | - |"
        if not args.no_grasp:
            g = grasp_items(model_dir, max(n // 6, 1))
            first, grasp_s, res = timed(lambda: backend.grasp_tests(model_dir, g, SimTestParams(), sim))
            grasp = (f"| {grasp_s:.2f} ({first:.1f}) | {len(g) / grasp_s:,.1f} | "
                     f"{sum(r.success_all6 for r in res)}/{len(g)} |")
        print(f"| {n} | {lift_s:.2f} ({lift_first:.1f}) | {n / lift_s:,.1f} | {reasons} {grasp}", flush=True)
        warm = True


if __name__ == "__main__":
    main()
