"""MuJoCo Warp step throughput on a dexdata model: N worlds of one hand, one object and the table.

    python benchmarks/mjwarp_step.py --hand-dir data/work/assets/hands/inspire --worlds 1 4 --steps 20
    python benchmarks/mjwarp_step.py --hand-dir ... --device cuda --worlds 256 1024 4096 8192 16384

The model is the one the ``mujoco`` backend builds (:mod:`dexdata.physics.mujoco.model`: the hand's
``sim_floating.urdf``, a CoACD-like convex cylinder of 3 cm radius resting on the table,
``MujocoParams.substeps`` MuJoCo steps per dexdata step), moved to MuJoCo Warp with ``put_model`` / ``put_data``; every world starts from the
same state, with the hand 10 cm above the object and its fingers driven through a closing sweep, so
the contacts are the object's on the table and the fingers' on the object where they reach it. It
measures the step rate only (no per-frame reads): world-steps per second and the equivalent lift
rollouts per second (a lift is 308 dexdata steps), and checks every world's
overflow flags (contact or constraint buffers too small invalidate the number). An upper bound of
what the ``mjwarp`` backend (issue #14) can reach, not the backend itself. Prints the machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np
import trimesh
import warp as wp

import mujoco_warp as mjw
from dexdata.machine import describe as machine
from dexdata.physics.mujoco.model import SUBSTEPS
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.types import SimObject

LIFT_STEPS = 308  # dexdata steps of a lift rollout (64 frames x 4 + a 0.5 s hold)


def build(hand_model_dir: Path) -> tuple[mujoco.MjModel, mujoco.MjData, np.ndarray]:
    """The compiled CPU model, its data at the start state, and (T, nu) control targets."""
    sim = MujocoRollout(hand_model_dir)
    radius, height = 0.03, 0.1
    parts = [np.asarray(trimesh.creation.cylinder(radius=radius, height=height, sections=24).vertices)]
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, height / 2]
    compiled = sim.compiled(SimObject(tuple(parts), pose, "cylinder"))
    m = compiled.model
    # MuJoCo Warp refuses mjDSBL_AUTORESET (the CPU backend sets it so a diverged state stays
    # visible); MuJoCo Warp never resets a world by itself, so the flag is cleared for it
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    d = mujoco.MjData(m)
    d.qpos[compiled.obj_qadr:compiled.obj_qadr + 7] = [0.0, 0.0, height / 2, 1.0, 0.0, 0.0, 0.0]
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    start = np.zeros(m.nu)
    start[compiled.act[:3]] = [-0.05, 0.0, height + 0.1]  # the root 10 cm above the object's top
    d.qpos[compiled.qadr[:3]] = start[compiled.act[:3]]
    mujoco.mj_forward(m, d)
    closed = start.copy()
    fingers = compiled.act[6:]
    closed[fingers] = np.where(m.actuator_ctrllimited[fingers] > 0, 0.8 * hi[fingers] + 0.2 * lo[fingers], 0.5)
    sweep = np.linspace(0.0, 1.0, 64)[:, None]
    ctrl = (1 - sweep) * start + sweep * closed
    return m, d, ctrl


def run(m: mujoco.MjModel, d: mujoco.MjData, ctrl: np.ndarray, nworld: int, steps: int, device: str,
        nconmax: int, njmax: int) -> dict:
    with wp.ScopedDevice(device):
        model = mjw.put_model(m)
        data = mjw.put_data(m, d, nworld=nworld, nconmax=nconmax, njmax=njmax)
        ctrl_wp = [wp.array(np.tile(c, (nworld, 1)).astype(np.float32), dtype=float) for c in ctrl]
        # warm-up (kernel compile), then a graph of SUBSTEPS steps where the device allows it
        wp.copy(data.ctrl, ctrl_wp[0])
        mjw.step(model, data)
        wp.synchronize()
        graph = None
        if wp.get_device(device).is_cuda:
            with wp.ScopedCapture() as capture:
                for _ in range(SUBSTEPS):
                    mjw.step(model, data)
            graph = capture.graph
        t0 = time.perf_counter()
        for i in range(steps):
            wp.copy(data.ctrl, ctrl_wp[min(i // 4, len(ctrl_wp) - 1)])
            if graph is not None:
                wp.capture_launch(graph)
            else:
                for _ in range(SUBSTEPS):
                    mjw.step(model, data)
        wp.synchronize()
        seconds = time.perf_counter() - t0
        overflow = data.overflow.numpy()
        ncon = int(data.nacon.numpy()[0]) if hasattr(data, "nacon") else -1
        qpos = data.qpos.numpy()
    return {"nworld": nworld, "seconds": seconds, "steps": steps, "overflow_worlds": int(np.count_nonzero(overflow)),
            "overflow_bits": int(np.bitwise_or.reduce(overflow)) if len(overflow) else 0, "contacts": ncon,
            "finite": bool(np.isfinite(qpos).all())}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--hand-dir", type=Path, required=True, help="a hand's assets folder (its model/ sub-folder)")
    p.add_argument("--worlds", type=int, nargs="+", default=[1, 4])
    p.add_argument("--steps", type=int, default=20, help="dexdata steps timed (each = SUBSTEPS MuJoCo steps)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--nconmax", type=int, default=64, help="contacts allocated per world")
    p.add_argument("--njmax", type=int, default=512, help="constraint rows allocated per world")
    args = p.parse_args()
    wp.init()
    m, d, ctrl = build(args.hand_dir / "model")
    print(f"machine: {machine(args.device)}; mujoco {mujoco.__version__}, mujoco_warp {mjw.__version__ if hasattr(mjw, '__version__') else '?'}")
    print(f"model: {args.hand_dir.name} + cylinder + table: nq {m.nq}, nv {m.nv}, nu {m.nu}, ngeom {m.ngeom}; "
          f"{SUBSTEPS} MuJoCo steps per dexdata step; nconmax {args.nconmax}, njmax {args.njmax} per world")
    print("| worlds | dexdata steps | seconds | world-steps/s (dexdata) | lift rollouts/s equivalent | "
          "contacts (all worlds, last step) | worlds overflowed | finite |")
    print("|---:|---:|---:|---:|---:|---:|---:|:--:|")
    for n in args.worlds:
        r = run(m, d, ctrl, n, args.steps, args.device, args.nconmax, args.njmax)
        rate = n * r["steps"] / r["seconds"]
        print(f"| {n} | {r['steps']} | {r['seconds']:.2f} | {rate:,.0f} | {rate / LIFT_STEPS:,.1f} | {r['contacts']} | "
              f"{r['overflow_worlds']} (bits {r['overflow_bits']}) | {'yes' if r['finite'] else 'NO'} |")


if __name__ == "__main__":
    main()
