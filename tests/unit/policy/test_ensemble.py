"""dexdata.policy.ensemble: ACT's temporal ensembling, checked against its definition."""

from __future__ import annotations

import numpy as np
import pytest

from dexdata.policy.ensemble import TemporalEnsembler


@pytest.mark.parametrize("decay", [0.0, 0.01, 0.5])
def test_ensembled_action_is_acts_weighted_mean(decay):
    rng = np.random.default_rng(0)
    envs, horizon, dof, steps = 3, 4, 2, 9
    chunks = [rng.normal(size=(envs, horizon, dof)) for _ in range(steps)]
    ens = TemporalEnsembler(envs, horizon, dof, decay)
    for t, chunk in enumerate(chunks):
        got = ens.step(chunk)
        # every chunk queried at s (t - H < s <= t) predicts step t at its index t - s; oldest first
        preds = np.stack([chunks[s][:, t - s] for s in range(max(0, t - horizon + 1), t + 1)])
        w = np.exp(-decay * np.arange(len(preds)))
        want = np.einsum("i,ied->ed", w, preds) / w.sum()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_first_step_and_reset_use_the_new_chunk_alone():
    ens = TemporalEnsembler(1, 3, 1, 0.01)
    c = np.arange(3.0).reshape(1, 3, 1)
    assert ens.step(c)[0, 0] == 0.0
    ens.step(c + 10)
    ens.reset()
    assert ens.step(c + 100)[0, 0] == 100.0


def test_constant_chunks_give_that_constant_and_bad_shapes_fail():
    ens = TemporalEnsembler(2, 5, 3, 0.2)
    for _ in range(7):
        out = ens.step(np.full((2, 5, 3), 1.5))
    np.testing.assert_allclose(out, 1.5, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="expected"):
        ens.step(np.zeros((2, 4, 3)))
