"""DexSimple's training losses (paper section 4 and appendix), each switchable by a zero weight.

Poses are decoded with :class:`~dexdata.model.pose.PoseCodec` and put through the hand's forward
kinematics (the same :class:`~dexdata.grasp.hand.HandGeometry` the optimiser uses), in the
object-centred frame where the object's point cloud lives.

- ``recon``: mean squared error of the normalised pose vectors (every frame).
- ``kl``: KL(N(mu, sigma^2) || N(0, I)), summed over the latent, mean over the batch.
- ``sdf``: sum over hand spheres of relu(r - min_p ||c - p||)^2 (point-sphere SDF of the paper),
  on the predicted pose of every frame, mean over the batch. Zero when every sphere is clear of
  every object point by its radius.
- ``dis``: contact distance. The contact candidates of the hand that are within
  ``contact_threshold_m`` of the object in the *data* pose are that pose's contacts; the loss is the
  sum of their distances to the object's nearest point in the *predicted* pose (the learning
  counterpart of E_dis: it pulls the predicted fingers onto the surface where the data has them).
- ``smooth``: sum over consecutive frames of ||g_t - g_{t-1}||^2 (multi-frame models only).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dexdata.grasp.hand import HandGeometry
from dexdata.model.pose import PoseCodec

TERMS = ("recon", "kl", "sdf", "dis", "smooth")


@dataclass(frozen=True)
class LossWeights:
    """The paper's weights (appendix table "Parameters for DexSimple")."""

    recon: float = 1.0
    kl: float = 1e-4
    sdf: float = 1e-4
    dis: float = 1e-4
    smooth: float = 1e-5


def _min_dist(x: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(B, K, 3) queries, (B, N, 3) points -> (B, K) distance to the nearest point.

    The nearest point is found without autograd and the distance to it recomputed with it: the
    same value and gradient as differentiating the min over all N, without cdist's backward."""
    with torch.no_grad():
        nearest = torch.cdist(x, points).argmin(-1)  # (B, K)
    p = torch.gather(points, 1, nearest[..., None].expand(-1, -1, 3))
    return (x - p).norm(dim=-1)


def hand_points(hand: HandGeometry, codec: PoseCodec, x: torch.Tensor, contact: bool = False):
    """Sphere centres (B*F, S, 3) [and contact candidate points (B*F, C, 3)] of decoded poses."""
    pos, rot, q = codec.decode(x.reshape(-1, x.shape[-1]))
    link_pos, link_rot = hand.links(pos, rot, q)
    spheres = hand.spheres_world(link_pos, link_rot)
    if not contact:
        return spheres
    ids = torch.arange(hand.num_contacts, device=x.device).expand(link_pos.shape[0], -1)
    pts, _ = hand.contacts_world(link_pos, link_rot, ids)
    return spheres, pts


def _pair_dist(q: torch.Tensor, points: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """(K, 3) queries, each against the (N, 3) points of its pose ``points[pose[k]]`` -> (K,) distance
    to the nearest (found without autograd, as :func:`_min_dist`)."""
    with torch.no_grad():
        nearest = torch.empty(len(q), dtype=torch.long, device=q.device)
        for s in range(0, len(q), 4096):  # bounded memory: 4096 x N x 3 floats at a time
            sl = slice(s, s + 4096)
            nearest[sl] = (points[pose[sl]] - q[sl, None]).square().sum(-1).argmin(-1)
    return (q - points[pose, nearest]).norm(dim=-1)


def _bounding_spheres(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre (B, 3) and radius (B,) of a sphere holding each pose's points."""
    centre = 0.5 * (points.amax(1) + points.amin(1))
    return centre, (points - centre[:, None]).norm(dim=-1).amax(1)


def sdf_loss(spheres: torch.Tensor, radius: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Per pose: sum_s relu(r_s - min_p ||c_s - p||)^2. ``spheres`` (B, S, 3), ``points`` (B, N, 3).

    A sphere farther than its radius from the points' bounding sphere contributes exactly 0 (value
    and gradient), so only the others are measured against the points."""
    b, s, _ = spheres.shape
    with torch.no_grad():
        centre, extent = _bounding_spheres(points)
        near = (spheres - centre[:, None]).norm(dim=-1) - extent[:, None] < radius
        pose, sphere = torch.nonzero(near, as_tuple=True)
    out = spheres.new_zeros(b)
    if len(pose) == 0:
        return out + 0.0 * spheres.sum()
    d = _pair_dist(spheres[pose, sphere], points, pose)
    return out.index_add(0, pose, torch.relu(radius[sphere] - d).square())


def contact_mask(hand: HandGeometry, codec: PoseCodec, x: torch.Tensor, points: torch.Tensor,
                 threshold_m: float) -> torch.Tensor:
    """(B*F, C) bool: the contact candidates within ``threshold_m`` of the object in data poses ``x``
    (B, F, D); ``points`` (B*F, N, 3). Depends on the data only, so training computes it once."""
    with torch.no_grad():
        _, data_contacts = hand_points(hand, codec, x, contact=True)
        return _min_dist(data_contacts, points) < threshold_m


def contact_loss(pred_contacts: torch.Tensor, mask: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Per pose: sum over the data pose's contacts (``mask``, see :func:`contact_mask`) of the
    predicted candidate's distance to the object (only the masked candidates are measured)."""
    pose, cand = torch.nonzero(mask, as_tuple=True)
    out = pred_contacts.new_zeros(mask.shape[0])
    if len(pose) == 0:
        return out + 0.0 * pred_contacts.sum()
    d = _pair_dist(pred_contacts[pose, cand], points, pose)
    return out.index_add(0, pose, d)


def kl_loss(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    return -0.5 * (1.0 + logvar - mu.square() - logvar.exp()).sum(-1)


def smooth_loss(x: torch.Tensor) -> torch.Tensor:
    """(B, F, D) -> (B,): sum_t ||x_t - x_(t-1)||^2 (zero for one frame)."""
    return (x[:, 1:] - x[:, :-1]).square().sum((-1, -2))


def dexsimple_losses(hand: HandGeometry, codec: PoseCodec, x: torch.Tensor, x_hat: torch.Tensor,
                     mu: torch.Tensor, logvar: torch.Tensor, points: torch.Tensor, weights: LossWeights,
                     contact_threshold_m: float = 0.005, data_contact_mask: torch.Tensor | None = None,
                     contact_points: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Every term (batch means) and the weighted ``loss``. ``x``, ``x_hat`` (B, F, D); ``points``
    (B, N, 3) each pose's object points in the object-centred frame (the SDF's); ``data_contact_mask``
    (B*F, C) the data poses' contacts when precomputed (:func:`contact_mask`); ``contact_points``
    (B, N', 3) the points the contact distance is measured to (default ``points``; articulation:
    the moving part's, while the SDF keeps part and base)."""
    b, f, _ = x.shape
    out = {"recon": (x_hat - x).square().mean(), "kl": kl_loss(mu, logvar).mean(),
           "smooth": smooth_loss(x_hat).mean()}
    zero = x_hat.new_zeros(())
    pts = points.repeat_interleave(f, dim=0) if f > 1 else points
    cpts = pts if contact_points is None else (contact_points.repeat_interleave(f, dim=0) if f > 1 else contact_points)
    if weights.sdf or weights.dis:
        need_contacts = bool(weights.dis)
        pred = hand_points(hand, codec, x_hat, contact=need_contacts)
        spheres = pred[0] if need_contacts else pred
        out["sdf"] = sdf_loss(spheres, hand.sphere_radius, pts).reshape(b, f).sum(-1).mean() if weights.sdf else zero
        if need_contacts:
            mask = data_contact_mask if data_contact_mask is not None else contact_mask(
                hand, codec, x, cpts, contact_threshold_m)
            out["dis"] = contact_loss(pred[1], mask, cpts).reshape(b, f).sum(-1).mean()
        else:
            out["dis"] = zero
    else:
        out["sdf"] = out["dis"] = zero
    out["loss"] = sum(getattr(weights, k) * out[k] for k in TERMS)
    return out
