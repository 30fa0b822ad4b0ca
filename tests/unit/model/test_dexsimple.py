"""DexSimple on a real hand (inspire, built from its description) and real object point clouds."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
import torch

from dexdata.grasp.hand import HandGeometry
from dexdata.model.cvae import Conditions, DexSimple, ModelSpec
from dexdata.model.data import TrainingDataError, load_points_obj, pose_set
from dexdata.model.losses import LossWeights, dexsimple_losses, hand_points, sdf_loss
from dexdata.model.pose import PoseCodec
from dexdata.model.train import TrainParams, load_checkpoint, save_checkpoint, train_dexsimple

SMALL = dict(pointnet_layers=(3, 16, 32, 64, 32), cvae_layers=(32, 64, 32), latent_dim=8)


@pytest.fixture(scope="module")
def hand(hand_assets):
    return HandGeometry.load(hand_assets("inspire"))


@pytest.fixture(scope="module")
def clouds(object_assets):
    work = object_assets()
    dirs = {d.name: d for d in sorted((work / "assets" / "objects").iterdir())}
    pts = torch.as_tensor(np.stack([load_points_obj(d) * 0.08 for d in dirs.values()]), dtype=torch.float32)
    return dirs, pts


def _codec(hand):
    return PoseCodec(hand.lower, hand.upper, 0.2)


def _poses(hand, n, seed=0, dist_m=0.12):
    """Hand roots on a sphere around the object origin, random joints inside the limits."""
    g = torch.Generator().manual_seed(seed)
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    pos = d * dist_m
    rot = torch.linalg.qr(torch.randn(n, 3, 3, generator=g))[0]
    rot = rot * torch.sign(torch.linalg.det(rot))[:, None, None]
    q = hand.lower + torch.rand(n, hand.num_dof, generator=g) * (hand.upper - hand.lower)
    return pos, rot, q


def test_pose_codec_round_trip(hand):
    codec = _codec(hand)
    pos, rot, q = _poses(hand, 5)
    x = codec.encode(pos, rot, q)
    assert x.shape == (5, 9 + hand.num_dof)
    assert x[:, 9:].abs().max() <= 1.0 + 1e-6
    p2, r2, q2 = codec.decode(x)
    assert torch.allclose(p2, pos, atol=1e-6) and torch.allclose(r2, rot, atol=1e-5)
    assert torch.allclose(q2, q, atol=1e-5)
    with pytest.raises(ValueError, match="pose vectors"):
        codec.decode(x[:, :-1])


@pytest.mark.parametrize("conditions", [(), ("point",), ("rotation", "translation", "joints", "point")])
@pytest.mark.parametrize("frames", [1, 3])
def test_shapes_and_conditioning(hand, clouds, conditions, frames):
    _, pts = clouds
    codec = _codec(hand)
    spec = ModelSpec(pose_dim=codec.dim, num_frames=frames, conditions=conditions, num_points=pts.shape[1],
                     global_points=64, **SMALL)
    model = DexSimple(spec)
    b = 6
    pos, rot, q = _poses(hand, b)
    x = codec.encode(pos, rot, q)[:, None].expand(b, frames, -1).contiguous()
    cond = Conditions(obj_index=torch.arange(b) % len(pts), point_index=torch.arange(b) * 7, key_pose=x[:, -1])
    x_hat, mu, logvar = model(pts, x, cond, generator=torch.Generator().manual_seed(0))
    assert x_hat.shape == (b, frames, codec.dim) and mu.shape == logvar.shape == (b, 8)
    s = model.sample(pts, cond, generator=torch.Generator().manual_seed(1))
    assert s.shape == (b, frames, codec.dim) and torch.isfinite(s).all()
    # same z, another condition point: another pose (the point feature reaches the decoder)
    if "point" in conditions:
        other = Conditions(obj_index=cond.obj_index, point_index=cond.point_index + 1, key_pose=cond.key_pose)
        s2 = model.sample(pts, other, generator=torch.Generator().manual_seed(1))
        assert not torch.allclose(s, s2)
        with pytest.raises(ValueError, match="point_index"):
            model.sample(pts, Conditions(obj_index=cond.obj_index, key_pose=cond.key_pose))
    if "rotation" in conditions:
        with pytest.raises(ValueError, match="key_pose"):
            model.sample(pts, Conditions(obj_index=cond.obj_index, point_index=cond.point_index))


def test_bad_spec_is_rejected():
    with pytest.raises(ValueError, match="unknown"):
        ModelSpec(pose_dim=15, conditions=("colour",))
    with pytest.raises(ValueError, match="bad model shape"):
        ModelSpec(pose_dim=15, num_points=256, global_points=512)


def test_sdf_loss_zero_when_clear_positive_when_inside(hand, clouds):
    _, pts = clouds
    codec = _codec(hand)
    pos, rot, q = _poses(hand, 2, dist_m=0.6)  # far from the 8 cm object
    spheres = hand_points(hand, codec, codec.encode(pos, rot, q)[:, None])
    assert float(sdf_loss(spheres, hand.sphere_radius, pts[:1].expand(2, -1, -1)).max()) == 0.0
    inside = spheres.clone()
    inside[:, 0] = pts[0, 0]  # the first sphere's centre on an object point
    loss = sdf_loss(inside, hand.sphere_radius, pts[:1].expand(2, -1, -1))
    r0 = float(hand.sphere_radius[0])
    assert torch.allclose(loss, torch.full((2,), r0 ** 2), rtol=1e-5)


@pytest.mark.parametrize("term", ["recon", "kl", "sdf", "dis", "smooth"])
def test_each_loss_decreases_on_a_tiny_overfit_case(hand, clouds, object_assets, term):
    _, pts = clouds
    codec = _codec(hand)
    frames = 3 if term == "smooth" else 1
    spec = ModelSpec(pose_dim=codec.dim, num_frames=frames, conditions=(), num_points=pts.shape[1], global_points=64,
                     **SMALL)
    torch.manual_seed(0)
    model = DexSimple(spec)
    pos, rot, q = _poses(hand, 4, dist_m=0.09)
    x = codec.encode(pos, rot, q)[:, None].expand(4, frames, -1).contiguous()
    if frames > 1:
        x = x + 0.3 * torch.randn(x.shape, generator=torch.Generator().manual_seed(3))
    weights = LossWeights(**{k: (1.0 if k == term else 0.0) for k in ("recon", "kl", "sdf", "dis", "smooth")})
    obj = torch.tensor([0, 1, 0, 1])
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    gen = torch.Generator().manual_seed(0)
    values = []
    for _ in range(40):
        x_hat, mu, logvar = model(pts, x, Conditions(obj_index=obj), generator=gen)
        out = dexsimple_losses(hand, codec, x, x_hat, mu, logvar, pts[obj], weights, contact_threshold_m=1.0)
        values.append(float(out[term]))
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
    assert values[0] > 0
    assert np.mean(values[-5:]) < 0.7 * values[0], values


def _grasp_table(hand, object_ids, pos, rot, q, obj_pos=(0.0, 0.0, 0.05)):
    from scipy.spatial.transform import Rotation

    n = len(pos)
    xyzw = Rotation.from_matrix(rot.numpy()).as_quat()
    return pa.table({
        "object_id": object_ids, "scale_m": [0.08] * n, "pose_id": [0] * n,
        "object_pos_world_m": [list(obj_pos)] * n, "object_quat_wxyz_world": [[1.0, 0, 0, 0]] * n,
        "root_pos_world_m": (pos.numpy() + np.asarray(obj_pos)).tolist(),
        "root_quat_wxyz_world": xyzw[:, [3, 0, 1, 2]].tolist(), "joint_pos_rad": q.numpy().tolist()})


def test_training_set_checkpoint_round_trip_and_errors(hand, clouds, tmp_path, hand_assets):
    dirs, _ = clouds
    codec = _codec(hand)
    ids = list(dirs)
    pos, rot, q = _poses(hand, 6)
    table = _grasp_table(hand, [ids[i % 2] for i in range(6)], pos, rot, q)
    data = pose_set(table, dirs, codec, point_index=np.arange(6))
    assert len(data) == 6 and len(data.items) == 2 and data.points_objc_m.shape[0] == 2
    # the encoded pose is in the object-centred frame: the object's origin is subtracted
    assert torch.allclose(codec.decode(data.x[:, 0])[0], pos, atol=1e-5)
    spec = ModelSpec(pose_dim=codec.dim, num_points=data.points_objc_m.shape[1], global_points=64, **SMALL)
    model = DexSimple(spec)
    history = train_dexsimple(model, hand, codec, data, TrainParams(steps=3, batch_size=4, log_every=0), 0)
    assert len(history) == 3 and all(np.isfinite(h["loss"]) for h in history)
    ckpt_path = tmp_path / "m.pt"
    save_checkpoint(ckpt_path, model, hand, codec, TrainParams(steps=3), history, {"data_sha256": data.digest()})
    ckpt = load_checkpoint(ckpt_path, hand)
    cond = Conditions(obj_index=data.item_index, point_index=data.point_index)
    a = model.sample(data.points_objc_m, cond, generator=torch.Generator().manual_seed(0))
    b = ckpt.model.sample(data.points_objc_m, cond, generator=torch.Generator().manual_seed(0))
    assert torch.equal(a, b) and ckpt.meta["provenance"]["data_sha256"] == data.digest()
    other = HandGeometry.load(hand_assets("ability"))
    with pytest.raises(ValueError, match="checkpoint of hand 'inspire'"):
        load_checkpoint(ckpt_path, other)
    # bad input: NaN pose names the row; an object without assets names the object
    bad = table.to_pylist()
    bad[2]["root_pos_world_m"] = [float("nan"), 0.0, 0.0]
    with pytest.raises(TrainingDataError, match="row 2"):
        pose_set(pa.Table.from_pylist(bad, schema=table.schema), dirs, codec)
    with pytest.raises(TrainingDataError, match="no asset folder"):
        pose_set(table, {ids[0]: dirs[ids[0]]}, codec)
    (tmp_path / "empty" / "points").mkdir(parents=True)
    with pytest.raises(TrainingDataError, match="points.npy: object point cloud is missing"):
        load_points_obj(tmp_path / "empty")


def test_culled_sdf_and_contact_losses_equal_the_brute_force_ones():
    from dexdata.model.losses import contact_loss

    g = torch.Generator().manual_seed(0)
    points = torch.randn(3, 200, 3, generator=g) * 0.05
    spheres = (torch.randn(3, 40, 3, generator=g) * 0.06).requires_grad_(True)
    radius = torch.rand(40, generator=g) * 0.02 + 0.005
    fast = sdf_loss(spheres, radius, points)
    (g_fast,) = torch.autograd.grad(fast.sum(), spheres)
    ref = torch.relu(radius - torch.cdist(spheres, points).amin(-1)).square().sum(-1)
    (g_ref,) = torch.autograd.grad(ref.sum(), spheres)
    assert fast.min() >= 0 and fast.max() > 0
    assert torch.allclose(fast, ref, atol=1e-7) and torch.allclose(g_fast, g_ref, atol=1e-6)
    mask = torch.rand(3, 40, generator=g) < 0.3
    fast = contact_loss(spheres, mask, points)
    ref = (torch.cdist(spheres, points).amin(-1) * mask).sum(-1)
    assert torch.allclose(fast, ref, atol=1e-6)
