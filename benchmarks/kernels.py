"""Kernel benchmark: sphere-mesh penetration (E_sdf) queries per second, forward + backward.

    python benchmarks/kernels.py [--batches 64 512 4096] [--spheres 244] [--devices cpu cuda]

A Shadow-like hand of S collision spheres (radii 5-12 mm) per grasp, B grasps, against a
20k-face torus object resting on a table box (two meshes per sphere: the object and the scene).
Sphere centres lie in a band of -10..+30 mm around the object surface (most queries find the
surface within the 50 mm query radius, some spheres penetrate), the realistic case during
optimisation. One timed call is ``sphere_penetration(...)`` then ``energy.sum().backward()``.

Printed: the machine, then per device and B the best and median time per call, sphere queries per second
(B * S / t) and sphere-mesh queries per second (B * S * 2 / t), and the share of grasps
with a penetrating sphere. Warp CPU kernels run
single-threaded, so the CPU numbers do not grow with the number of cores.
"""

from __future__ import annotations

from dexdata.machine import describe as machine

import argparse
import time

import numpy as np



def scene(seed: int):
    """(object, table) trimeshes: a 20k-face torus resting on a 1 m x 1 m x 2 cm table box."""
    import trimesh

    obj = trimesh.creation.torus(0.06, 0.025, major_sections=100, minor_sections=100)
    obj.apply_translation((0.0, 0.0, 0.025))
    table = trimesh.creation.box((1.0, 1.0, 0.02))
    table.apply_translation((0.0, 0.0, -0.01))
    return obj, table


def sphere_centres(obj, B: int, S: int, seed: int) -> np.ndarray:
    """(B, S, 3) float32 centres in a band of -10..+30 mm around the object surface."""
    import trimesh

    rng = np.random.default_rng(seed)
    pts, face = trimesh.sample.sample_surface(obj, B * S, seed=seed)
    off = rng.uniform(-0.01, 0.03, size=(B * S, 1))
    return (pts + off * obj.face_normals[face]).astype(np.float32).reshape(B, S, 3)


def bench(device: str, B: int, S: int, bank, centres: np.ndarray, radii: np.ndarray, min_s: float):
    import torch

    from dexdata.kernels.penetration import sphere_penetration

    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    c = torch.tensor(centres, device=device, requires_grad=True)
    r = torch.tensor(radii, device=device)
    obj = torch.zeros(B, dtype=torch.int32, device=device)
    scene_idx = torch.tensor([1], dtype=torch.int32, device=device)

    def call():
        c.grad = None
        e = sphere_penetration(c, r, bank, obj, scene_idx, 0.05)
        e.sum().backward()
        return e

    e = call()  # warm-up (kernel load / compile)
    sync()
    times, start = [], time.perf_counter()
    while len(times) < 3 or time.perf_counter() - start < min_s:
        t0 = time.perf_counter()
        call()
        sync()
        times.append(time.perf_counter() - t0)
    pen = float((e > 0).float().mean())
    return float(np.min(times)), float(np.median(times)), pen


def main() -> None:
    import torch

    from dexdata.kernels.meshes import MeshBank
    from dexdata.kernels_setup import init_warp

    p = argparse.ArgumentParser()
    p.add_argument("--batches", type=int, nargs="*", default=[64, 512, 4096])
    p.add_argument("--spheres", type=int, default=244)
    p.add_argument("--devices", nargs="*", default=None, help="default: cpu, and cuda when available")
    p.add_argument("--min-seconds", type=float, default=1.0, help="time each case for at least this long")
    p.add_argument("--kernel-cache", default=None)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    init_warp(args.kernel_cache)
    devices = args.devices or (["cpu"] + (["cuda"] if torch.cuda.is_available() else []))
    obj, table = scene(args.seed)
    rng = np.random.default_rng(args.seed)
    radii = rng.uniform(0.005, 0.012, args.spheres).astype(np.float32)
    print(f"machine: {machine('cuda' if torch.cuda.is_available() else 'cpu')}")
    print(f"object: torus, {len(obj.faces)} faces, + table box ({len(table.faces)} faces); "
          f"S = {args.spheres} spheres; query radius 50 mm; forward + backward\n")
    print("times: best (median) of the repeated calls; the rates use the best (shared machines are noisy)\n")
    print(f"{'device':<8} {'B':>6} {'ms/call':>18} {'M sphere q/s':>13} {'M sphere-mesh q/s':>18} {'grasps pen.':>11}")
    for device in devices:
        bank = MeshBank.from_trimesh([obj, table], device)
        for B in args.batches:
            centres = sphere_centres(obj, B, args.spheres, args.seed + B)
            t, t_med, pen = bench(device, B, args.spheres, bank, centres, radii, args.min_seconds)
            n = B * args.spheres
            ms = f"{1000 * t:.2f} ({1000 * t_med:.2f})"
            print(f"{device:<8} {B:>6} {ms:>18} {n / t / 1e6:>13.3f} {2 * n / t / 1e6:>18.3f} {pen:>11.2f}")


if __name__ == "__main__":
    main()
