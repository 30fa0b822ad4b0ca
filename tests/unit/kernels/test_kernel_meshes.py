"""MeshBank: construction, ids per device, validation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
import warp as wp

from dexdata.kernels_setup import init_warp
from dexdata.kernels.meshes import MeshBank

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA"))]


@pytest.fixture(scope="module", autouse=True)
def _warp():
    init_warp(None)


@pytest.mark.parametrize("device", DEVICES)
def test_bank_ids_and_bounds(device):
    box = trimesh.creation.box((0.1, 0.08, 0.06))
    ico = trimesh.creation.icosphere(2, radius=0.05)
    bank = MeshBank.from_trimesh([box, ico], device)
    assert len(bank) == 2
    ids = bank.ids(device)
    assert ids.dtype == wp.uint64 and ids.shape == (2,) and str(ids.device) == str(wp.get_device(device))
    assert len(set(ids.numpy().tolist())) == 2
    lower, upper = bank.bounds(torch.device(device))
    np.testing.assert_allclose(lower.numpy()[0], [-0.05, -0.04, -0.03], atol=1e-7)
    np.testing.assert_allclose(upper.numpy()[1], [0.05, 0.05, 0.05], atol=1e-6)
    assert bank.ids(device) is ids  # built once


def test_bank_other_device_built_on_request():
    bank = MeshBank([(np.eye(3), np.array([[0, 1, 2]]))], "cpu")
    assert bank.ids("cpu").shape == (1,)
    if torch.cuda.is_available():
        assert str(bank.ids("cuda").device).startswith("cuda")


@pytest.mark.parametrize("bad, match", [
    ([], "at least one"),
    ([(np.zeros((4, 2)), np.array([[0, 1, 2]]))], r"\(V, 3\)"),
    ([(np.eye(3), np.array([[0, 1, 3]]))], "index outside"),
    ([(np.eye(3), np.array([[0.0, 1.0, 2.0]]))], "integers"),
    ([(np.full((3, 3), np.nan), np.array([[0, 1, 2]]))], "NaN"),
])
def test_bank_rejects_bad_meshes(bad, match):
    with pytest.raises(ValueError, match=match):
        MeshBank(bad, "cpu")
