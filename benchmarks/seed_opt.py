"""Seed-optimisation benchmark: per-step time, grasps per minute at 6000 steps, term split.

    # on a machine with the assets built (data/work): write the inputs (hand + objects)
    python benchmarks/seed_opt.py prepare --hands shadow inspire --out benchmarks/results/seed_inputs.pkl
    # anywhere with torch + warp (CPU or CUDA): run
    python benchmarks/seed_opt.py run --inputs benchmarks/results/seed_inputs.pkl --device cuda \\
        --batches 256 1024 4096 16384 --steps 20

The inputs file holds the hands' models, spheres and contact candidates and the object meshes
posed on the table, so the run needs neither the asset stage nor SAPIEN. Grasps per minute at
6000 steps = B * 60 / (6000 * seconds per step), timed after ``--warmup-steps`` steps of
optimisation (the hands have then reached their objects, where the distance queries cost the most).
The term split times each energy term's forward + backward alone at the largest batch; "tests/s"
counts sphere-mesh distance tests of E_sdf (every sphere against the object and the table, most
of them settled by the bounding box or the distance grid without a BVH query).
"""

from __future__ import annotations

from dexdata.machine import describe as machine

import argparse
import pickle
import time
from pathlib import Path

import numpy as np
import torch



def prepare(args) -> None:
    from dexdata.grasp.hand import HandGeometry
    from dexdata.objects.items import shard_items

    work = Path(args.workdir)
    hands = {h: HandGeometry.read_parts(work / "assets" / "hands" / h) for h in args.hands}
    dirs = sorted((work / "assets" / "objects").iterdir())[: args.objects]
    items = shard_items(dirs, [args.scale], "table", 1)
    objects = [{"vertices": np.asarray(it.mesh_world.vertices), "faces": np.asarray(it.mesh_world.faces),
                "origin": it.object_pos_world, "quat": it.object_quat_wxyz_world, "object_id": it.object_id,
                "scale_m": it.scale_m, "pose_id": it.pose_id} for it in items]
    from dexdata.config import load_config

    grasp_cfg = load_config(*args.config)["grasp"]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump({"hands": hands, "objects": objects, "grasp_cfg": grasp_cfg}, f)
    print(f"wrote {args.out}: hands {list(hands)}, {len(objects)} objects")


def _sync(device):
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def run(args) -> None:
    import trimesh

    from dexdata.grasp.energy import EnergyWeights, GraspEnergy
    from dexdata.grasp.hand import HandGeometry, rot6d_to_matrix
    from dexdata.grasp.init import InitParams, initial_poses
    from dexdata.grasp.optimizer import AnnealingParams, optimise
    from dexdata.objects.items import table_mesh
    from dexdata.kernels.meshes import MeshBank
    from dexdata.kernels.penetration import sphere_penetration
    from dexdata.kernels_setup import init_warp

    init_warp(args.kernel_cache)
    with open(args.inputs, "rb") as f:
        data = pickle.load(f)
    dev = args.device
    meshes = [trimesh.Trimesh(o["vertices"], o["faces"], process=False) for o in data["objects"]]
    n_obj = len(meshes)
    print(f"machine: {machine(dev)}")
    print(f"objects: {n_obj} (faces {min(len(m.faces) for m in meshes)}-{max(len(m.faces) for m in meshes)}) + table\n")
    rows = []
    for hand_name, parts in data["hands"].items():
        hand = HandGeometry.from_parts(parts, dev)
        bank = MeshBank.from_trimesh(meshes + [table_mesh()], dev)
        for batch in args.batches:
            per = int(np.ceil(batch / n_obj))
            starts = [initial_poses(hand, m.convex_hull, per, np.random.default_rng(k), InitParams(), True)
                      for k, m in enumerate(meshes)]
            x0 = {k: torch.cat([s[k] for s in starts])[:batch] for k in starts[0]}
            obj = torch.arange(n_obj, device=dev, dtype=torch.int32).repeat_interleave(per)[:batch]
            origin = torch.as_tensor(np.stack([o["origin"] for o in data["objects"]]), device=dev,
                                     dtype=torch.float32)[obj.long()]
            energy = GraspEnergy(hand, bank, obj, torch.tensor([n_obj], device=dev, dtype=torch.int32), origin,
                                 EnergyWeights())
            gen = torch.Generator(device=dev).manual_seed(0)
            try:
                # warm-up: kernel load, and `--warmup-steps` of optimisation so the timed steps see hands
                # near their objects (far-away starts make the culled distance queries look cheaper)
                warm = optimise(energy, *(x0[k] for k in ("root_pos_world", "root_rot6d", "q", "contact_ids")),
                                AnnealingParams(steps=max(2, args.warmup_steps)), gen, log_every=0)
                x0 = {"root_pos_world": warm.root_pos_world, "root_rot6d": warm.root_rot6d, "q": warm.q,
                      "contact_ids": warm.contact_ids}
                _sync(dev)
                t0 = time.perf_counter()
                optimise(energy, *(x0[k] for k in ("root_pos_world", "root_rot6d", "q", "contact_ids")),
                         AnnealingParams(steps=args.steps), gen, log_every=0)
                _sync(dev)
            except torch.cuda.OutOfMemoryError:
                print(f"{hand_name} B={batch}: out of memory")
                break
            step_s = (time.perf_counter() - t0) / args.steps
            mem = torch.cuda.max_memory_allocated() / 2**30 if dev.startswith("cuda") else float("nan")
            gpm = batch * 60.0 / (6000 * step_s)
            rows.append((hand_name, hand.num_spheres, batch, step_s * 1e3, gpm, mem))
            print(f"{hand_name:<8} spheres {hand.num_spheres:>4} B {batch:>6}: {step_s * 1e3:8.2f} ms/step, "
                  f"{gpm:10.0f} grasps/min at 6000 steps, peak GPU mem {mem:.2f} GiB", flush=True)
        # term split at the largest batch that ran
        x = torch.cat([x0["root_pos_world"], x0["root_rot6d"], x0["q"]], 1).requires_grad_(True)
        ids = x0["contact_ids"]
        pos, r6, q = x[:, :3], x[:, 3:9], x[:, 9:]

        def timed(fn, reps=5):
            fn()
            _sync(dev)
            t = time.perf_counter()
            for _ in range(reps):
                fn()
            _sync(dev)
            return (time.perf_counter() - t) / reps * 1e3

        def fk():
            lp, lr = hand.links(pos, rot6d_to_matrix(r6), q)
            return hand.spheres_world(lp, lr)

        def fk_bw():
            c = fk()
            torch.autograd.grad(c.sum(), x)

        centers = fk().detach().requires_grad_(True)

        def sdf_bw():
            e = sphere_penetration(centers, hand.sphere_radius, bank, obj, energy.scene_indices, 1.0)
            torch.autograd.grad(e.sum(), centers)

        def all_bw():
            t = energy.terms(pos, r6, q, ids)
            torch.autograd.grad(t["energy"].sum(), x)

        t_fk, t_sdf, t_all = timed(fk_bw), timed(sdf_bw), timed(all_bw)
        b = x.shape[0]
        queries = b * hand.num_spheres * 2
        print(f"  term split at B={b}: FK+spheres fwd+bwd {t_fk:.2f} ms, E_sdf kernel fwd+bwd {t_sdf:.2f} ms "
              f"({queries / (t_sdf / 1e3) / 1e6:.1f} M sphere-mesh tests/s), all terms fwd+bwd {t_all:.2f} ms, "
              f"rest (contacts, E_fc, E_self, E_joint, autograd) {t_all - t_fk - t_sdf:.2f} ms\n", flush=True)
    if args.quality_hand:
        quality(args, data, meshes)
    print("| hand | spheres | batch | ms/step | grasps/min @6000 | peak GPU GiB |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2f} | {r[4]:.0f} | {r[5]:.2f} |")


def _items(data, meshes):
    from dexdata.objects.items import Item

    return [Item(o["object_id"], float(o["scale_m"]), int(o["pose_id"]), m, np.asarray(o["origin"]),
                 np.asarray(o["quat"])) for o, m in zip(data["objects"], meshes)]


def quality(args, data, meshes) -> None:
    """Full-length optimisation of one hand on every object; the raw result goes to a pickle that
    ``evaluate`` turns into a grasp table with metrics (SAPIEN) on a machine with the assets."""
    from dexdata.grasp.hand import HandGeometry
    from dexdata.grasp.batch import optimise_items

    hand = HandGeometry.from_parts(data["hands"][args.quality_hand], args.device)
    cfg = dict(data["grasp_cfg"])
    cfg.update(steps=args.quality_steps, grasps_per_item=args.quality_grasps, batch_size=10**7,
               annealing={**cfg.get("annealing", {}), "stepsize_period": 50, "annealing_period": 30},
               init={**cfg.get("init", {}), "distance_lower_m": 0.2, "distance_upper_m": 0.3})
    _sync(args.device)
    t0 = time.perf_counter()
    res, summary = optimise_items(hand, _items(data, meshes), cfg, 0, "table")
    _sync(args.device)
    seconds = time.perf_counter() - t0
    n = len(res["energy"])
    print(f"quality run {hand.name}: {n} grasps x {args.quality_steps} steps in {seconds:.1f} s "
          f"({n * 60 / seconds:.0f} grasps/min end to end), non-finite {summary['non_finite']}", flush=True)
    with open(args.quality_out, "wb") as f:
        pickle.dump({"hand": hand.name, "joint_names": hand.joint_names, "res": res, "cfg": cfg,
                     "summary": summary, "seconds": seconds, "machine": machine(args.device)}, f)


def evaluate(args) -> None:
    """Metrics (SR in SAPIEN, Q1, penetration, entropy) of a quality run's kept grasps."""
    import trimesh

    from dexdata.grasp.batch import grasp_table
    from dexdata.seed.stage import object_rows
    from dexdata.metrics.grasps import evaluate_grasps, format_summary

    with open(args.inputs, "rb") as f:
        data = pickle.load(f)
    with open(args.quality, "rb") as f:
        q = pickle.load(f)
    meshes = [trimesh.Trimesh(o["vertices"], o["faces"], process=False) for o in data["objects"]]
    items = _items(data, meshes)
    cfg = q["cfg"]
    table = grasp_table(q["hand"], q["joint_names"], items, q["res"], cfg["keep"], "table", cfg["grasps_per_item"])
    work = Path(args.workdir)
    dirs = sorted({work / "assets" / "objects" / o["object_id"] for o in data["objects"]})
    print(f"{q['hand']}: {len(q['res']['energy'])} grasps optimised on {q['machine']} in {q['seconds']:.0f} s; "
          f"kept {table.num_rows} by the energy thresholds {cfg['keep']}")
    _, summary = evaluate_grasps(table, work, {"metrics": cfg.get("metrics", {})}, simulate=True,
                                 object_rows=object_rows(dirs, work, sorted({o["scale_m"] for o in data["objects"]})))
    print(format_summary(summary))


def main() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("prepare")
    a.add_argument("--workdir", default="data/work")
    a.add_argument("--hands", nargs="+", default=["shadow"])
    a.add_argument("--objects", type=int, default=8)
    a.add_argument("--scale", type=float, default=0.08)
    a.add_argument("--out", default="benchmarks/results/seed_inputs.pkl")
    b = sub.add_parser("run")
    b.add_argument("--inputs", default="benchmarks/results/seed_inputs.pkl")
    b.add_argument("--device", default="cpu")
    b.add_argument("--batches", type=int, nargs="+", default=[16, 64, 256])
    b.add_argument("--steps", type=int, default=10)
    b.add_argument("--kernel-cache", default=None)
    b.add_argument("--warmup-steps", type=int, default=200,
                   help="optimisation steps before the timed ones (from the far-away starts to near the object)")
    b.add_argument("--quality-hand", default=None, help="also run a full-length optimisation of this hand")
    b.add_argument("--quality-steps", type=int, default=6000)
    b.add_argument("--quality-grasps", type=int, default=32, help="grasps per object")
    b.add_argument("--quality-out", default="benchmarks/results/quality.pkl")
    c = sub.add_parser("evaluate")
    c.add_argument("--inputs", default="benchmarks/results/seed_inputs.pkl")
    c.add_argument("--quality", default="benchmarks/results/quality.pkl")
    c.add_argument("--workdir", default="data/work")
    a.add_argument("--config", nargs="*", default=[])
    args = p.parse_args()
    {"prepare": prepare, "run": run, "evaluate": evaluate}[args.cmd](args)


if __name__ == "__main__":
    main()
