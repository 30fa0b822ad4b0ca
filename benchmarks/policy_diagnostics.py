"""Why a benchmark policy fails on its own training demonstrations: open-loop errors and the
table oracle (docs/benchmark.md, "Policy quality"; docs/benchmarks.md).

    python benchmarks/policy_diagnostics.py open-loop --observations benchmark/lift/inspire/observations.parquet \\
        --model benchmark/lift/inspire/bc_pointnet/data-1.0/policy.pt --task lift --hand inspire
    python benchmarks/policy_diagnostics.py closed-loop --observations ... --release <release> --task lift \\
        --hand inspire --split train [--model policy.pt | --oracle]

``open-loop``: on every training step of the observation table (the checkpoint's demonstrations,
its horizon), the checkpoint's chunk against the recorded one, mean absolute error per group of
dimensions (root position m, root rotation rad, fingers rad), at the chunk's first action (k = 0)
and over every real action, next to "hold the current qpos" (offset 0). For DexSimple also the
decode at the posterior mean (the encoder sees the recorded chunk): low there but high at z = 0
means the z = 0 decode is not what training fitted (docs/decisions.md, the KL weight).

``closed-loop``: one episode per demonstration of the split (``reset(options={"demo_id": ...})``,
not the seeded draws of the benchmark, which repeat demonstrations), the benchmark's loop
(:func:`dexdata.policy.rollout.run_episode`'s steps and ensembling). ``--oracle``: the network is
replaced by the training table: the recorded chunk (as offsets from the current qpos) of the
training step nearest to the observation in standardised [qpos, centroid]; it succeeding on the
train split shows the observation, action representation, chunk alignment, ensembling and reset
agree between training and evaluation.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch

from dexdata.envs import env_id
from dexdata.policy.data import ObservationSet, centre_cloud, observation_set, read_observations
from dexdata.policy.ensemble import TemporalEnsembler
from dexdata.policy.nets import PolicySpec
from dexdata.policy.rollout import TEST_SEEN_FRACTION
from dexdata.policy.train import load_policy, normalised_state

GROUPS = {"root_pos_m": slice(0, 3), "root_rot_rad": slice(3, 6), "fingers_rad": slice(6, None)}


class TableOracle:
    """The recorded chunk of the nearest training step (module docstring), as a policy."""

    def __init__(self, data: ObservationSet):
        self.spec = PolicySpec(kind="bc_pointnet", num_dof=data.num_dof, horizon=int(data.delta.shape[1]),
                               num_points=int(data.points_centred_m.shape[1]),
                               global_points=int(data.points_centred_m.shape[1]))
        self.key = torch.cat([data.qpos, data.centroid_world_m], -1)
        self.scale = self.key.std(0).clamp_min(1e-3)
        self.delta = data.delta

    def chunk(self, points_centred_m, centroid_world_m, qpos):
        key = torch.cat([qpos.float(), centroid_world_m.float()], -1)
        nearest = ((self.key[None] - key[:, None]) / self.scale).square().sum(-1).argmin(-1)
        return qpos.float()[:, None, :] + self.delta[nearest]


def group_errors(err: torch.Tensor, mask: torch.Tensor) -> dict:
    """``err`` (M, H, D) absolute errors -> mean per group at k = 0 and over every real action."""
    real = err[mask]
    return {name: {"k0": float(err[:, 0, g].mean()), "all_k": float(real[:, g].mean())} for name, g in GROUPS.items()}


def open_loop(args) -> dict:
    policy = load_policy(args.model, args.hand, args.task)
    data = observation_set(read_observations(args.observations), policy.spec.horizon, 1.0, 0, args.observations)
    if sorted(policy.meta["demo_ids"]) != data.demo_ids:
        raise ValueError(f"{args.model}: trained on other demonstrations than {args.observations}'s train split "
                         "(a fraction of them?): the open-loop check is on a checkpoint's own training steps")
    pts = data.points_centred_m[:, :policy.spec.num_points]
    true = data.qpos[:, None, :] + data.delta
    with torch.no_grad():
        pred = torch.cat([policy.chunk(pts[i:i + 256], data.centroid_world_m[i:i + 256], data.qpos[i:i + 256])
                          for i in range(0, len(data), 256)])
    out = {"rows": len(data), "policy": group_errors((pred - true).abs(), data.mask),
           "hold_qpos": group_errors(data.delta.abs(), data.mask),
           "final_loss": policy.meta["history"][-1]["loss"], "train_steps": len(policy.meta["history"])}
    if policy.spec.kind == "dexsimple":
        n = policy.normaliser.tensors()
        state = normalised_state(data.qpos, data.centroid_world_m, n)
        target = (data.delta - n["delta_mean"]) / n["delta_std"]
        net = policy.net
        with torch.no_grad():
            f_obj, c = net.cvae.condition(pts, net._cond(state))
            mu = net.cvae(pts, net._pad(target), net._cond(state))[1]
            at_mu = net.cvae.decode(mu, f_obj, c)[..., :policy.spec.num_dof] * n["delta_std"] + n["delta_mean"]
        out["posterior_mean_decode"] = group_errors((at_mu - data.delta).abs(), data.mask)
    return out


def closed_loop(args) -> dict:
    table = read_observations(args.observations)
    if args.oracle:
        data = observation_set(table, args.horizon, 1.0, 0, args.observations)
        policy = TableOracle(data)
    else:
        policy = load_policy(args.model, args.hand, args.task)
    env = gym.make(env_id(args.task, args.hand), release=str(args.release), split=args.split,
                   num_points=policy.spec.num_points, split_seed=args.split_seed,
                   test_seen_fraction=TEST_SEEN_FRACTION)
    episodes, t0 = [], time.perf_counter()
    try:
        for demo in env.unwrapped.source.demos:
            obs, _ = env.reset(options={"demo_id": demo.demo_id})
            ens = TemporalEnsembler(1, policy.spec.horizon, policy.spec.num_dof, args.temporal_decay)
            done, info = False, {}
            while not done:
                qpos = obs["qpos"][0].numpy().astype(np.float32)
                centred, centroid = centre_cloud(obs["object_points_world_m"][0].numpy().astype(np.float32))
                chunk = policy.chunk(torch.from_numpy(centred)[None], torch.from_numpy(centroid)[None],
                                     torch.from_numpy(qpos)[None])
                obs, _, term, trunc, info = env.step(torch.as_tensor(ens.step(chunk.numpy()), dtype=torch.float32))
                done = bool(term[0]) or bool(trunc[0])
            episodes.append({"demo_id": demo.demo_id, "success": bool(info["success"][0]),
                             "failure_reason": str(info.get("failure_reason", ""))})
    finally:
        env.close()
    return {"split": args.split, "success": sum(e["success"] for e in episodes), "episodes": len(episodes),
            "wall_s": time.perf_counter() - t0, "per_episode": episodes}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=["open-loop", "closed-loop"])
    p.add_argument("--observations", required=True)
    p.add_argument("--task", required=True)
    p.add_argument("--hand", required=True)
    p.add_argument("--model")
    p.add_argument("--release")
    p.add_argument("--split", default="train")
    p.add_argument("--split-seed", type=int, default=0)
    p.add_argument("--temporal-decay", type=float, default=0.01)
    p.add_argument("--oracle", action="store_true", help="closed-loop: the training table instead of a network")
    p.add_argument("--horizon", type=int, default=50, help="the oracle's chunk length")
    args = p.parse_args()
    if args.mode == "open-loop" and not args.model:
        p.error("open-loop needs --model")
    if args.mode == "closed-loop" and not (args.release and (args.model or args.oracle)):
        p.error("closed-loop needs --release and --model or --oracle")
    torch.set_num_threads(1)
    result = open_loop(args) if args.mode == "open-loop" else closed_loop(args)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
