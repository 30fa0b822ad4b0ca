"""DexSimple as a policy acts at z = 0: its decode there must follow the observation, not collapse
to the training set's mean chunk (the KL weight of :class:`~dexdata.policy.nets.PolicyLossWeights`,
docs/decisions.md)."""

from __future__ import annotations

import pytest
import torch

from dexdata.policy.data import observation_set, read_observations
from dexdata.policy.nets import PolicySpec
from dexdata.policy.train import TrainParams, normalised_state, train_policy

from _policy_obs import NUM_DOF, NUM_POINTS, write_observations

SMALL = dict(num_dof=NUM_DOF, horizon=5, num_points=NUM_POINTS, global_points=NUM_POINTS,
             pointnet_layers=(3, 16, 32, 64, 32), hidden_layers=(64, 64), latent_dim=16)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = write_observations(tmp_path_factory.mktemp("obs") / "obs.parquet", demos=6, steps=12)
    return observation_set(read_observations(path), horizon=5, fraction=1.0, seed=0, path=path)


def test_the_z0_decode_follows_the_observation(data):
    spec = PolicySpec(kind="dexsimple", **SMALL)
    net, norm, hist = train_policy(spec, data, TrainParams(steps=150, batch_size=32, lr=3e-3, log_every=0), seed=1)
    n = norm.tensors()
    state = normalised_state(data.qpos, data.centroid_world_m, n)
    target = (data.delta - n["delta_mean"]) / n["delta_std"]
    m = data.mask[..., None].expand_as(target)
    pred = net.act(data.points_centred_m, state)
    err = (pred - target).abs()[m].mean()
    # the best observation-blind chunk: the per-(step of chunk, joint) mean over the training rows
    mean_chunk = (target * m).sum(0) / m.sum(0).clamp_min(1)
    blind = (mean_chunk[None] - target).abs()[m].mean()
    assert err < 0.5 * blind, (float(err), float(blind))
    # what training fitted is what z = 0 decodes: the posterior stays at the prior (KL ~ 0), so the
    # decode at the posterior mean of the recorded chunk is the z = 0 decode
    with torch.no_grad():
        f_obj, c = net.cvae.condition(data.points_centred_m, net._cond(state))
        mu = net.cvae(data.points_centred_m, net._pad(target), net._cond(state))[1]
        at_mu = net.cvae.decode(mu, f_obj, c)[..., :NUM_DOF]
    kl = sum(h["kl"] for h in hist[-10:]) / 10
    assert kl < 0.1, kl
    assert (at_mu - pred).abs()[m].mean() < 0.1 * blind, (float((at_mu - pred).abs()[m].mean()), float(blind))
    assert torch.isfinite(pred).all()
