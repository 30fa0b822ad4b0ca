"""dexdata.policy.nets / train: real torch training, a checkpoint round trip, curves."""

from __future__ import annotations

import csv
from dataclasses import asdict

import numpy as np
import pytest
import torch

from dexdata.model.train import OptimiserParams
from dexdata.model.train import TrainParams as ModelTrainParams
from dexdata.policy.data import observation_set, read_observations
from dexdata.policy.nets import PolicySpec
from dexdata.policy.train import Policy, TrainParams, load_policy, save_policy, train_policy, write_curves

from _policy_obs import NUM_DOF, NUM_POINTS, write_observations

SMALL = dict(num_dof=NUM_DOF, horizon=5, num_points=NUM_POINTS, global_points=NUM_POINTS,
             pointnet_layers=(3, 16, 32, 64, 32), hidden_layers=(32, 64, 32), latent_dim=8)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = write_observations(tmp_path_factory.mktemp("obs") / "obs.parquet", demos=6, steps=12)
    return observation_set(read_observations(path), horizon=5, fraction=1.0, seed=0, path=path)


@pytest.mark.parametrize("kind", ["bc_pointnet", "dexsimple"])
def test_training_lowers_the_loss_and_is_seeded(kind, data):
    spec = PolicySpec(kind=kind, **SMALL)
    params = TrainParams(steps=60, batch_size=16, lr=3e-3, log_every=0)
    net, norm, hist = train_policy(spec, data, params, seed=3)
    assert len(hist) == 60
    first, last = np.mean([h["loss"] for h in hist[:5]]), np.mean([h["loss"] for h in hist[-5:]])
    assert last < 0.7 * first, (first, last)
    _, _, again = train_policy(spec, data, params, seed=3)
    assert [h["loss"] for h in again] == [h["loss"] for h in hist]


@pytest.mark.parametrize("kind", ["bc_pointnet", "dexsimple"])
def test_checkpoint_round_trip_and_other_hand_refused(kind, data, tmp_path):
    spec = PolicySpec(kind=kind, **SMALL)
    net, norm, hist = train_policy(spec, data, TrainParams(steps=3, batch_size=8, log_every=0), seed=0)
    path = tmp_path / f"{kind}.pt"
    save_policy(path, net, spec, norm, TrainParams(steps=3, batch_size=8), hist,
                {"hand": "inspire", "task": "lift", "release": "r", "release_sha256": "ab" * 32, "fraction": 1.0})
    policy = load_policy(path, "inspire", "lift")
    assert policy.spec == spec and policy.meta["release_sha256"] == "ab" * 32 and policy.meta["history"] == hist
    pts, cen, q = data.points_centred_m[:4], data.centroid_world_m[:4], data.qpos[:4]
    chunk = policy.chunk(pts, cen, q)
    assert chunk.shape == (4, 5, NUM_DOF)
    direct = Policy(net, spec, norm, {}).chunk(pts, cen, q)
    torch.testing.assert_close(chunk, direct, rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"a policy of hand 'inspire' cannot drive hand 'shadow'"):
        load_policy(path, "shadow", "lift")
    with pytest.raises(ValueError, match=r"a policy of task 'lift', not 'articulation'"):
        load_policy(path, "inspire", "articulation")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt: not a readable checkpoint"):
        load_policy(tmp_path / "junk.pt", "inspire", "lift")


def test_curves_csv_and_png(data, tmp_path):
    spec = PolicySpec(kind="dexsimple", **SMALL)
    _, _, hist = train_policy(spec, data, TrainParams(steps=4, batch_size=8, log_every=0), seed=0)
    write_curves(hist, tmp_path / "c.csv", tmp_path / "c.png", "dexsimple")
    rows = list(csv.DictReader(open(tmp_path / "c.csv")))
    assert [r["step"] for r in rows] == ["0", "1", "2", "3"] and {"recon", "kl", "smooth", "loss"} <= set(rows[0])
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_shape_mismatch_is_refused(data):
    with pytest.raises(ValueError, match="policy of 9 x 5"):
        train_policy(PolicySpec(kind="bc_pointnet", **{**SMALL, "num_dof": 9}), data, TrainParams(steps=1), 0)


def test_training_parameters_share_the_models_checks():
    """One parameter shape for both trainers (dexdata.model.train.OptimiserParams): the benchmark's
    defaults, its fields in order, the shared checks and the config block's unknown keys."""
    assert TrainParams() == TrainParams(steps=2000, batch_size=64, lr=1e-3, weight_decay=1e-4, log_every=100)
    assert list(asdict(TrainParams())) == ["steps", "batch_size", "lr", "weight_decay", "log_every"]
    assert isinstance(TrainParams(), OptimiserParams) and isinstance(ModelTrainParams(), OptimiserParams)
    assert list(asdict(ModelTrainParams())) == ["steps", "batch_size", "lr", "weights", "contact_threshold_m",
                                                "log_every"]  # as before: DexSimple's checkpoints are unchanged
    for bad in ({"steps": 0}, {"batch_size": 0}, {"lr": 0.0}):
        key = next(iter(bad))
        with pytest.raises(ValueError, match=f"bad training parameters {key}="):
            TrainParams(**bad)
        with pytest.raises(ValueError, match=f"bad training parameters {key}="):
            ModelTrainParams(**bad)
    assert TrainParams.from_config({"steps": 3}, "benchmark.train").steps == 3
    with pytest.raises(ValueError, match=r"benchmark.train: unknown keys \['stpes'\]"):
        TrainParams.from_config({"stpes": 3}, "benchmark.train")
    with pytest.raises(ValueError, match=r"generate.train: unknown keys \['stpes'\]"):
        ModelTrainParams.from_config({"stpes": 3, "weights": {"kl": 0.1}})
    assert ModelTrainParams.from_config({"steps": 5, "weights": {"kl": 0.1}}).weights.kl == 0.1
