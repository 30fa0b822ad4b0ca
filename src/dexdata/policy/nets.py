"""The two benchmark policies (paper section "Benchmarks"), over :mod:`dexdata.policy.data`'s inputs.

Both encode the centred object cloud with dexdata.model's :class:`~dexdata.model.pointnet.PointNet`
(the paper's layers (3, 64, 128, 1024, 256)) and predict a chunk of the next ``horizon`` actions
as normalised offsets from the current joint state, (B, H, D).

- :class:`BCPointNet` (BC w. PointNet): an MLP over [f_obj, state, centroid] -> H x D, trained
  with L1 on the real (not padded) actions, as ACT.
- :class:`DexSimplePolicy`: dexdata.model's :class:`~dexdata.model.cvae.DexSimple` CVAE with
  ``num_frames = H`` and ``pose_dim = D`` over the action chunk, conditioned on the observation:
  f_obj (always) and the key-pose conditions ``translation``, ``rotation``, ``joints``, whose
  slices (0:3, 3:9, 9:) together are the whole key-pose vector; the key pose given is the
  observation's [state, centroid] vector (D + 3 numbers, so ``pose_dim`` of the conditions'
  slicing is D + 3: the CVAE's pose is padded with 3 zero columns, see :meth:`_pad`). At
  inference z is the prior's mean (0), so the policy is deterministic.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from dexdata.model.cvae import Conditions, DexSimple, ModelSpec, mlp
from dexdata.model.losses import kl_loss, smooth_loss
from dexdata.model.pointnet import PointNet

POLICIES = ("bc_pointnet", "dexsimple")
CENTROID_DIM = 3


@dataclass(frozen=True)
class PolicySpec:
    """Everything that fixes a policy network's shape (stored in every checkpoint)."""

    kind: str  # bc_pointnet | dexsimple
    num_dof: int  # D: the release's frame width (6 root + actuated joints)
    horizon: int = 50  # actions per chunk (the paper's n = 50)
    num_points: int = 512
    global_points: int = 512  # leading points the PointNet pools over (docs of dexdata.model.pointnet)
    pointnet_layers: tuple[int, ...] = (3, 64, 128, 1024, 256)
    hidden_layers: tuple[int, ...] = (256, 512, 256)  # BC head / CVAE encoder and decoder
    latent_dim: int = 256  # DexSimple only

    def __post_init__(self):
        if self.kind not in POLICIES:
            raise ValueError(f"policy {self.kind!r}: not one of {list(POLICIES)}")
        if self.horizon < 1 or self.num_dof < 7 or not 1 <= self.global_points <= self.num_points:
            raise ValueError(f"bad policy shape: {self}")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "PolicySpec":
        d = dict(d)
        for k in ("pointnet_layers", "hidden_layers"):
            d[k] = tuple(d[k])
        return PolicySpec(**d)


class BCPointNet(nn.Module):
    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec = spec
        self.pointnet = PointNet(spec.pointnet_layers)
        sizes = [self.pointnet.feature_dim + spec.num_dof + CENTROID_DIM, *spec.hidden_layers]
        self.head = mlp(sizes)
        self.out = nn.Linear(sizes[-1], spec.horizon * spec.num_dof)

    def forward(self, points: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """``points`` (B, P, 3) centred cloud, ``state`` (B, D + 3) normalised [qpos, centroid]
        -> normalised offsets (B, H, D)."""
        f_obj = self.pointnet(points, self.spec.global_points)[0]
        h = self.head(torch.cat([f_obj, state], -1))
        return self.out(h).reshape(-1, self.spec.horizon, self.spec.num_dof)

    def loss(self, points, state, target, mask, generator=None) -> dict[str, torch.Tensor]:
        """L1 over the real actions (``target`` (B, H, D), ``mask`` (B, H))."""
        pred = self(points, state)
        m = mask[..., None].to(pred.dtype)
        l1 = ((pred - target).abs() * m).sum() / (m.sum() * pred.shape[-1]).clamp_min(1.0)
        return {"l1": l1, "loss": l1}

    @torch.no_grad()
    def act(self, points: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        return self(points, state)


@dataclass(frozen=True)
class PolicyLossWeights:
    """DexSimple as a policy: the generator's reconstruction and smoothness weights (the paper's
    appendix table) and ACT's KL weight (10, not the generator's 1e-4: the policy decodes at z = 0,
    so the posterior must stay at the prior; docs/decisions.md); its SDF and contact terms need the
    hand's model in the object frame, which a release-only policy in joint space does not have."""

    recon: float = 1.0
    kl: float = 10.0
    smooth: float = 1e-5


class DexSimplePolicy(nn.Module):
    def __init__(self, spec: PolicySpec, weights: PolicyLossWeights = PolicyLossWeights()):
        super().__init__()
        self.spec = spec
        self.weights = weights
        self.cvae = DexSimple(ModelSpec(
            pose_dim=spec.num_dof + CENTROID_DIM, num_frames=spec.horizon, pointnet_layers=spec.pointnet_layers,
            cvae_layers=spec.hidden_layers, latent_dim=spec.latent_dim,
            conditions=("translation", "rotation", "joints"), num_points=spec.num_points,
            global_points=spec.global_points))

    def _pad(self, x: torch.Tensor) -> torch.Tensor:
        """(B, H, D) -> (B, H, D + 3): the CVAE's pose is the conditions' width; the last 3 are 0."""
        return torch.cat([x, x.new_zeros(*x.shape[:-1], CENTROID_DIM)], -1)

    def _cond(self, state: torch.Tensor) -> Conditions:
        return Conditions(obj_index=torch.arange(state.shape[0], device=state.device), key_pose=state)

    def loss(self, points, state, target, mask, generator=None) -> dict[str, torch.Tensor]:
        x = self._pad(target)
        x_hat, mu, logvar = self.cvae(points, x, self._cond(state), generator=generator)
        m = mask[..., None].to(x.dtype)
        d = self.spec.num_dof
        recon = ((x_hat[..., :d] - target).square() * m).sum() / (m.sum() * d).clamp_min(1.0)
        out = {"recon": recon, "kl": kl_loss(mu, logvar).mean(), "smooth": smooth_loss(x_hat[..., :d]).mean()}
        out["loss"] = sum(getattr(self.weights, k) * out[k] for k in ("recon", "kl", "smooth"))
        return out

    @torch.no_grad()
    def act(self, points: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The decoded chunk at z = 0 (the prior's mean): (B, H, D)."""
        f_obj, c = self.cvae.condition(points, self._cond(state))
        z = c.new_zeros(c.shape[0], self.spec.latent_dim)
        return self.cvae.decode(z, f_obj, c)[..., :self.spec.num_dof]


def build_policy(spec: PolicySpec) -> nn.Module:
    return BCPointNet(spec) if spec.kind == "bc_pointnet" else DexSimplePolicy(spec)
