"""surface_contact (E_dis distances, normals, closest points) against trimesh and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from dexdata.kernels_setup import init_warp
from dexdata.kernels.contact import surface_contact
from dexdata.kernels.meshes import MeshBank

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA"))]
MAX_DIST_M = 0.5


@pytest.fixture(scope="module", autouse=True)
def _warp():
    init_warp(None)


def _objects() -> dict[str, trimesh.Trimesh]:
    box = trimesh.creation.box((0.1, 0.08, 0.06))
    ico = trimesh.creation.icosphere(3, radius=0.05)
    torus = trimesh.creation.torus(0.05, 0.02)
    return {"box": box, "ico": ico, "torus": torus}


def _near_surface(mesh, n, seed, band_m=0.015):
    rng = np.random.default_rng(seed)
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    off = rng.uniform(-band_m, band_m, size=(n, 1))
    return (pts + off * mesh.face_normals[face]).astype(np.float32)


def _ref(mesh, pts):
    """(signed distance negative inside, closest point), float64, brute force over all triangles
    (trimesh.proximity.closest_point can miss the nearest face); sign from trimesh.proximity."""
    pts = pts.astype(np.float64)
    tri = mesh.triangles
    d = np.empty(len(pts))
    cp = np.empty((len(pts), 3))
    for i, p in enumerate(pts):
        c = trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), 0))
        dist = np.linalg.norm(c - p, axis=1)
        j = np.argmin(dist)
        d[i], cp[i] = dist[j], c[j]
    inside = trimesh.proximity.signed_distance(mesh, pts) > 0
    return np.where(inside, -d, d), cp


def _i32(x, device):
    return torch.as_tensor(np.asarray(x, dtype=np.int32), device=device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", ["box", "ico", "torus"])
def test_matches_trimesh(name, device):
    mesh = _objects()[name]
    bank = MeshBank.from_trimesh([mesh], device)
    pts = _near_surface(mesh, 300, seed=11)
    d, n, cp = surface_contact(torch.tensor(pts[None], device=device), bank, _i32([0], device), MAX_DIST_M)
    d, n, cp = (t[0].cpu().numpy() for t in (d, n, cp))
    ref_d, ref_cp = _ref(mesh, pts)
    np.testing.assert_allclose(d, ref_d, atol=2e-6)
    # the closest point is unique away from the medial axis: most points must match it exactly
    close = np.linalg.norm(cp - ref_cp, axis=1) < 1e-5
    assert close.mean() > 0.95
    np.testing.assert_allclose(np.linalg.norm(cp - pts, axis=1), np.abs(ref_d), atol=2e-6)
    # unit outward normals, pointing from the closest point to the point when outside
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    far = np.abs(d) > 1e-4
    along = np.einsum("ij,ij->i", n[far], (pts[far] - cp[far]) / d[far, None])
    np.testing.assert_allclose(along, 1.0, atol=1e-3)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", ["box", "ico", "torus"])
def test_gradient_central_differences(name, device):
    mesh = _objects()[name]
    bank = MeshBank.from_trimesh([mesh], device)
    pts = _near_surface(mesh, 150, seed=12, band_m=0.01)
    idx = _i32([0], device)
    p = torch.tensor(pts[None], device=device, requires_grad=True)
    d, n, _ = surface_contact(p, bank, idx, MAX_DIST_M)
    e_dis = d.abs().sum()
    e_dis.backward()
    grad = p.grad[0].cpu().numpy()
    eps = 1e-4
    fd = np.zeros_like(grad)
    g_shift = []
    for a in range(3):
        dp = torch.zeros(1, 1, 3, device=device)
        dp[..., a] = eps
        dpl, dmi = (surface_contact(p.detach() + s * dp, bank, idx, MAX_DIST_M)[0][0].cpu().numpy().astype(np.float64)
                    for s in (1, -1))
        fd[:, a] = (np.abs(dpl) - np.abs(dmi)) / (2 * eps)
        for s in (1, -1):
            q = (p.detach() + s * dp).requires_grad_(True)
            surface_contact(q, bank, idx, MAX_DIST_M)[0].abs().sum().backward()
            g_shift.append(q.grad[0].cpu().numpy())
    # away from the medial axis (gradient unchanged under the shifts) and from the surface (|d| kink)
    smooth = np.all([np.abs(g - grad).max(axis=1) < 1e-3 for g in g_shift], axis=0)
    ok = smooth & (np.abs(d[0].detach().cpu().numpy()) > 2 * eps)
    assert ok.mean() > 0.6
    np.testing.assert_allclose(grad[ok], fd[ok], atol=3e-3)
    # d distance / d p is the outward normal
    dn = np.sign(d[0].detach().cpu().numpy())[:, None] * n[0].cpu().numpy()
    np.testing.assert_allclose(grad[ok], dn[ok], atol=1e-4)


@pytest.mark.parametrize("device", DEVICES)
def test_batch_two_objects_equals_alone(device):
    objs = _objects()
    bank = MeshBank.from_trimesh([objs["ico"], objs["torus"]], device)
    p0, p1 = _near_surface(objs["ico"], 40, seed=13), _near_surface(objs["torus"], 40, seed=14)
    both = torch.tensor(np.stack([p0, p1, p1]), device=device, requires_grad=True)
    d, n, cp = surface_contact(both, bank, _i32([0, 1, 0], device), MAX_DIST_M)
    d.abs().sum().backward()
    for b, (pts, k) in enumerate([(p0, 0), (p1, 1), (p1, 0)]):
        q = torch.tensor(pts[None], device=device, requires_grad=True)
        d1, n1, cp1 = surface_contact(q, bank, _i32([k], device), MAX_DIST_M)
        d1.abs().sum().backward()
        torch.testing.assert_close(d[b], d1[0])
        torch.testing.assert_close(n[b], n1[0])
        torch.testing.assert_close(cp[b], cp1[0])
        torch.testing.assert_close(both.grad[b], q.grad[0])


@pytest.mark.parametrize("device", DEVICES)
def test_far_points_clamped_and_pulled_in(device):
    mesh = _objects()["ico"]
    bank = MeshBank.from_trimesh([mesh], device)
    pts = torch.tensor([[[0.5, 0.0, 0.0], [0.0, -0.3, 0.4], [0.0, 0.0, 0.0]]], device=device, requires_grad=True)
    d, n, cp = surface_contact(pts, bank, _i32([0], device), 0.02)
    d.abs().sum().backward()
    assert d[0, :2].tolist() == pytest.approx([0.02, 0.02])
    assert torch.all(n[0, :2] == 0) and torch.equal(cp[0, :2], pts[0, :2].detach())
    # descent (-grad) moves the far points towards the object centre
    to_centre = -pts.detach()[0, :2]
    assert torch.all((-pts.grad[0, :2] * to_centre).sum(-1) > 0)
    # the centre of the sphere is deep inside, beyond the query radius: still exact
    assert d[0, 2].item() == pytest.approx(-0.05, abs=2e-3)  # icosphere faces lie slightly inside r
    assert n[0, 2].norm().item() == pytest.approx(1.0, abs=1e-5)
    assert not n.requires_grad and not cp.requires_grad


def test_bad_inputs():
    bank = MeshBank.from_trimesh([_objects()["ico"]], "cpu")
    p = torch.zeros(2, 4, 3)
    p[0, 1, 2] = float("nan")
    with pytest.raises(ValueError, match="surface_contact: points_world contains NaN"):
        surface_contact(p, bank, _i32([0, 0], "cpu"), MAX_DIST_M)
    with pytest.raises(ValueError, match=r"\(B, K, 3\)"):
        surface_contact(torch.zeros(4, 3), bank, _i32([0], "cpu"), MAX_DIST_M)
    with pytest.raises(ValueError, match="object_mesh_index"):
        surface_contact(torch.zeros(2, 4, 3), bank, _i32([0], "cpu"), MAX_DIST_M)
    with pytest.raises(ValueError, match="object_mesh_index"):
        surface_contact(torch.zeros(1, 4, 3), bank, _i32([3], "cpu"), MAX_DIST_M)
