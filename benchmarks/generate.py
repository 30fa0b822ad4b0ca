"""Generate-stage benchmark: DexSimple sampling and post-optimisation rates, and whole rounds.

    # on a machine with the assets and a seed run (data/work): write the inputs
    python benchmarks/generate.py prepare --hands shadow --out benchmarks/results/gen_inputs.pkl
    # anywhere with torch + warp (CPU or CUDA): sampling alone and E_post, per batch size
    python benchmarks/generate.py run --inputs benchmarks/results/gen_inputs.pkl --device cuda \\
        --batches 1024 16384 65536
    # CPU, after `snakemake --cores 2 generate`: one whole round per hand, stage by stage
    python benchmarks/generate.py round --workdir data/work --hands shadow inspire ability

``run`` trains DexSimple on the seed poses for ``--train-steps`` (timed per step), then times
(a) sampling alone: PointNet + decoder for B proposals (proposals/s), (b) the 100-step E_post
refinement of B samples (poses/s), and reports the kept share. The inputs file holds the hands'
parts, the posed meshes and clouds of the seed items and the seed poses, so it needs neither the
asset stage nor SAPIEN. ``round`` reruns round 1 of the work folder's engine into a temporary
folder (propose -> plan -> simulate -> merge) and reports validated demonstrations per minute.
"""

from __future__ import annotations

import argparse
import pickle
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from dexdata.machine import describe as machine


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def prepare(args) -> None:
    import pyarrow.parquet as pq

    from dexdata.grasp.hand import HandGeometry
    from dexdata.objects.items import shard_items
    from dexdata.model.data import load_points_obj

    work = Path(args.workdir)
    from dexdata.config import load_config

    cfg = load_config(*args.config)
    dirs = sorted((work / "assets" / "objects").iterdir())
    items = shard_items(dirs, list(cfg["grasp"]["scales"]), cfg["grasp"]["scene"], int(cfg["grasp"]["poses_per_scale"]))
    out = {"hands": {}, "datasets": {}, "grasp_cfg": cfg["grasp"], "generate_cfg": cfg["generate"],
           "items": [{"key": (it.object_id, it.scale_m, it.pose_id), "vertices": np.asarray(it.mesh_world.vertices),
                      "faces": np.asarray(it.mesh_world.faces), "origin": it.object_pos_world,
                      "quat": it.object_quat_wxyz_world} for it in items],
           "clouds": {d.name: load_points_obj(d) for d in dirs if (d / "points" / "points.npy").is_file()}}
    for h in args.hands:
        out["hands"][h] = HandGeometry.read_parts(work / "assets" / "hands" / h)
        ds = work / "generate" / h / "round-0" / "dataset.parquet"
        src = [ds] if ds.is_file() else sorted((work / "seed" / h).glob("*.parquet"))
        import pyarrow as pa

        out["datasets"][h] = pa.concat_tables([pq.read_table(p).select(
            ["object_id", "scale_m", "pose_id", "object_pos_world_m", "object_quat_wxyz_world", "root_pos_world_m",
             "root_quat_wxyz_world", "joint_pos_rad"]) for p in src]).to_pylist()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump(out, f)
    print(f"wrote {args.out}: hands {list(out['hands'])}, {len(out['items'])} items, "
          f"{ {h: len(v) for h, v in out['datasets'].items()} } seed poses")


def run(args) -> None:
    import pyarrow as pa
    import trimesh

    from dexdata.generate.postopt import post_optimise
    from dexdata.generate.stage import model_spec
    from dexdata.grasp.hand import HandGeometry
    from dexdata.objects.items import Item
    from dexdata.kernels_setup import init_warp
    from dexdata.model.cvae import Conditions, DexSimple
    from dexdata.model.data import posed_points, pose_set
    from dexdata.model.pose import PoseCodec
    from dexdata.model.train import TrainParams, train_dexsimple

    init_warp(args.kernel_cache)
    with open(args.inputs, "rb") as f:
        data = pickle.load(f)
    dev = args.device
    gcfg = data["generate_cfg"]
    items = [Item(i["key"][0], float(i["key"][1]), int(i["key"][2]),
                  trimesh.Trimesh(i["vertices"], i["faces"], process=False), np.asarray(i["origin"]),
                  np.asarray(i["quat"])) for i in data["items"]]
    print(f"machine: {machine(dev)}")
    rows = []
    for hand_name, parts in data["hands"].items():
        hand = HandGeometry.from_parts(parts, dev)
        codec = PoseCodec(hand.lower, hand.upper, float(gcfg["model"].get("pos_scale_m", 0.05)))
        table = pa.Table.from_pylist(data["datasets"][hand_name])
        ds = pose_set(table, {}, codec, dev, point_index=np.zeros(table.num_rows, dtype=np.int64),
                      unit_clouds=data["clouds"])
        model_cfg = {**gcfg["model"], "global_points": args.global_points or gcfg["model"].get("global_points", 1024)}
        model = DexSimple(model_spec(hand, model_cfg, ds.points_objc_m.shape[1])).to(dev)
        params = TrainParams.from_config({**gcfg["train"], "steps": args.train_steps, "batch_size": args.train_batch,
                                          "log_every": 0})
        _sync(dev)
        t0 = time.perf_counter()
        train_dexsimple(model, hand, codec, ds, params, 0)
        _sync(dev)
        train_ms = (time.perf_counter() - t0) / args.train_steps * 1e3
        print(f"{hand_name}: train {train_ms:.1f} ms/step at batch {args.train_batch} "
              f"({len(ds)} poses, {len(ds.items)} items, global points {model.spec.global_points})", flush=True)
        usable = [k for k, it in enumerate(items) if it.object_id in data["clouds"]]
        clouds = torch.as_tensor(np.stack([posed_points(data["clouds"][items[k].object_id], items[k].scale_m,
                                                        items[k].object_quat_wxyz_world) for k in usable]),
                                 device=dev, dtype=torch.float32)
        gen = torch.Generator(device=dev).manual_seed(0)
        for b in args.batches:
            obj = torch.arange(b, device=dev) % len(usable)
            pidx = torch.randint(0, clouds.shape[1], (b,), device=dev, generator=gen)
            cond = Conditions(obj_index=obj, point_index=pidx)
            model.sample(clouds, cond, generator=gen)  # warm-up
            _sync(dev)
            t0 = time.perf_counter()
            x = model.sample(clouds, cond, generator=gen)
            _sync(dev)
            t_sample = time.perf_counter() - t0
            pos, rot, q = codec.decode(x[:, 0])
            origin = torch.as_tensor(np.stack([items[usable[k]].object_pos_world for k in obj.cpu().numpy()]),
                                     device=dev, dtype=torch.float32)
            q = torch.minimum(torch.maximum(q, hand.lower), hand.upper)
            item_index = np.array([usable[k] for k in obj.cpu().numpy()])
            post = {**gcfg["post_opt"], "batch_size": b}
            _sync(dev)
            t0 = time.perf_counter()
            res, _ = post_optimise(hand, items, item_index, (pos + origin).cpu().numpy(),
                                   torch.cat([rot[:, :, 0], rot[:, :, 1]], -1).cpu().numpy(), q.cpu().numpy(), post,
                                   0, data["grasp_cfg"]["scene"], "bench")
            _sync(dev)
            t_post = time.perf_counter() - t0
            keep = np.ones(b, bool)
            for k, lim in gcfg["keep"].items():
                keep &= res[k.removeprefix("max_")] <= lim
            rows.append((hand_name, b, b / t_sample, b / t_post, keep.mean()))
            print(f"  B {b:>6}: sampling {b / t_sample:10.0f} proposals/s, E_post {post['steps']} steps "
                  f"{b / t_post:8.0f} poses/s ({t_post:.2f} s), kept {keep.mean():.1%}", flush=True)
    print("\n| hand | batch | sampling proposals/s | E_post poses/s (100 steps) | kept after E_post |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:.0f} | {r[3]:.0f} | {r[4]:.1%} |")


def whole_round(args) -> None:
    from dexdata.config import load_config
    from dexdata.generate import stage
    from dexdata.kernels_setup import init_warp
    from dexdata.motion.stage import run_trajectory_shard
    from dexdata.sim.stage import simulate_shard

    cfg = load_config(*args.config)
    init_warp(args.kernel_cache)
    work = Path(args.workdir)
    print(f"machine: {machine('cpu')}")
    dirs = sorted((work / "assets" / "objects").iterdir())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for h in args.hands:
            hand_dir = work / "assets" / "hands" / h
            r0 = work / "generate" / h / "round-0" / "dataset.parquet"
            ckpt = work / "generate" / h / "round-1" / "dexsimple.pt"
            if not (r0.is_file() and ckpt.is_file()):
                print(f"{h}: no round 0 dataset / round 1 model under {work}: run `snakemake --cores 2 generate`")
                continue
            t = {}
            out = Path(tmp) / h
            t0 = time.perf_counter()
            p = stage.propose_round(hand_dir, ckpt, r0, dirs, cfg["grasp"], {k: v for k, v in cfg["generate"].items()
                                                                              if k != "rounds"},
                                    cfg["seed"], 1, "cpu", out / "r1-proposals.parquet")
            t["propose"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            run_trajectory_shard(hand_dir, out / "r1-proposals.parquet", dirs, cfg["grasp"], cfg["trajectories"],
                                 cfg["seed"], "cpu", out / "r1-trajectories.parquet")
            t["plan"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            simulate_shard(hand_dir, out / "r1-trajectories.parquet", dirs, cfg["simulate"], out / "r1-sim.parquet",
                           sim_cfg=cfg["objects"]["sim"])
            t["simulate"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            m = stage.merge_round(hand_dir, r0, out / "r1-proposals.parquet", [out / "r1-trajectories.parquet"],
                                  [out / "r1-sim.parquet"], dirs, cfg["generate"], cfg["seed"], 1, out / "r1.parquet")
            t["merge"] = time.perf_counter() - t0
            total = sum(t.values())
            rows.append((h, p["proposals"], p["kept"], m["successes"], t, total, m["successes"] * 60.0 / total))
            print(f"{h}: {p['proposals']} proposals, {p['kept']} kept, {m['successes']} validated in {total:.1f} s "
                  f"({ {k: round(v, 1) for k, v in t.items()} })", flush=True)
    print("\n| hand | proposals | kept after E_post | validated | propose s | plan s | simulate s | total s | validated/min |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for h, n, k, v, t, total, rate in rows:
        print(f"| {h} | {n} | {k} | {v} | {t['propose']:.1f} | {t['plan']:.1f} | {t['simulate']:.1f} | {total:.1f} "
              f"| {rate:.1f} |")


def main() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("prepare")
    a.add_argument("--workdir", default="data/work")
    a.add_argument("--hands", nargs="+", default=["shadow"])
    a.add_argument("--config", nargs="*", default=[])
    a.add_argument("--out", default="benchmarks/results/gen_inputs.pkl")
    b = sub.add_parser("run")
    b.add_argument("--inputs", default="benchmarks/results/gen_inputs.pkl")
    b.add_argument("--device", default="cpu")
    b.add_argument("--batches", type=int, nargs="+", default=[256, 1024])
    b.add_argument("--train-steps", type=int, default=20)
    b.add_argument("--train-batch", type=int, default=32)
    b.add_argument("--global-points", type=int, default=None)
    b.add_argument("--kernel-cache", default=None)
    c = sub.add_parser("round")
    c.add_argument("--workdir", default="data/work")
    c.add_argument("--hands", nargs="+", default=["shadow", "inspire", "ability"])
    c.add_argument("--config", nargs="*", default=[])
    c.add_argument("--kernel-cache", default=None)
    args = p.parse_args()
    {"prepare": prepare, "run": run, "round": whole_round}[args.cmd](args)


if __name__ == "__main__":
    main()
