"""Benchmark environments' point cloud: the cost of one observation's ray cast with and without the
hand's occlusion, and how much of the object the hand hides.

    python benchmarks/envs_camera.py --release data/releases/dexdata-default/0.1.0 --task lift --hand shadow

Each of the first ``--demos`` demonstrations of the split is replayed in its environment
(``DexLift-<hand>-v1`` / ``DexArticulate-<hand>-v1``, the default camera 640 x 480 px unless
``--width`` / ``--height``); at every control step the state's cloud is cast ``--repeat`` times by
the env's camera (the object and the hand's links, :class:`dexdata.envs.camera.ObjectCamera` with
occluders) and by a camera of the object alone (the previous observation), each call the whole
``points`` (pixel window, occluder culling, warp cast, sampling to ``--points``). Printed: the
machine, per-observation milliseconds (median, mean, p90) of both, the visible object pixels of
both (mean) and the share the hand hides (mean over the steps, and at most).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np

import dexdata.envs  # noqa: F401 (registers the environments)
from dexdata.envs import ObjectCamera, env_id
from dexdata.machine import describe


def _ms(values: list[float]) -> dict[str, float]:
    v = sorted(values)
    return {"median": round(1e3 * statistics.median(v), 2), "mean": round(1e3 * statistics.fmean(v), 2),
            "p90": round(1e3 * v[int(0.9 * (len(v) - 1))], 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--release", required=True)
    ap.add_argument("--task", default="lift", choices=["lift", "articulation"])
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--split", default="train")
    ap.add_argument("--demos", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--points", type=int, default=512)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    print(describe())
    env = gym.make(env_id(args.task, args.hand), release=args.release, split=args.split, num_points=args.points,
                   camera={"width_px": args.width, "height_px": args.height})
    base = env.unwrapped
    t_alone, t_hand, n_alone, n_hand = [], [], [], []
    try:
        for demo in base.source.demos[:args.demos]:
            _, info = env.reset(options={"demo_id": demo.demo_id})
            camera = base._camera(demo)
            scale = float(demo.row["object_scale_m"]) if args.task == "lift" else 1.0
            alone = ObjectCamera({n: (np.asarray(m.vertices) * scale, np.asarray(m.faces))
                                  for n, m in base.source.object_meshes(str(demo.row["object_id"])).items()},
                                 base.camera_params)
            actions = np.concatenate([demo.frames, np.repeat(demo.frames[-1:], info["horizon_steps"] - len(demo.frames),
                                                             axis=0)])
            for action in actions:
                parts, links = base.rollout.part_poses_world(), base.rollout.hand_link_poses_world()
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    _, k = alone.points(parts, args.points)
                    t1 = time.perf_counter()
                    _, j = camera.points(parts, args.points, links)
                    t2 = time.perf_counter()
                    t_alone.append(t1 - t0)
                    t_hand.append(t2 - t1)
                n_alone.append(k)
                n_hand.append(j)
                env.step(action)
    finally:
        env.close()
    a, h = np.asarray(n_alone, float), np.asarray(n_hand, float)
    hidden = 1.0 - h[a > 0] / a[a > 0]
    print(json.dumps({"task": args.task, "hand": args.hand, "demos": min(args.demos, len(base.source.demos)),
                      "observations": len(n_alone), "image_px": [args.width, args.height],
                      "object_alone_ms": _ms(t_alone), "with_hand_ms": _ms(t_hand),
                      "visible_px_alone_mean": round(float(a.mean()), 1),
                      "visible_px_with_hand_mean": round(float(h.mean()), 1),
                      "hidden_share_mean": round(float(hidden.mean()), 3) if len(hidden) else None,
                      "hidden_share_max": round(float(hidden.max()), 3) if len(hidden) else None}, indent=1))


if __name__ == "__main__":
    main()
