"""The DexSimple CVAE: PointNet-conditioned encoder and decoder over N_frames x N_DOF pose vectors.

    c          = [f_obj, (R), (T), (theta), (f_p)]            conditions (f_obj always)
    mu, logvar = Enc([g, c])                                  MLP (256, 512, 256) -> 2 x latent
    z          = mu + exp(logvar / 2) * eps
    g_hat      = Dec([z, f_obj, c])                           f_obj re-emphasised at the latent

Optional conditions (``ModelSpec.conditions``): ``rotation`` (6D), ``translation`` and ``joints``
of the pose's key frame (normalised as :mod:`dexdata.model.pose` does) and ``point`` (the local
feature f_p of the pose's associated object point, the debias condition). At sampling time the
caller gives the same conditions; z is drawn from N(0, I). ``task`` (articulation) is the object's
joint type and target direction (:func:`dexdata.grasp.articulation.task_condition`, 5 numbers).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from dexdata.model.pointnet import PointNet

CONDITIONS = ("rotation", "translation", "joints", "point", "task")
TASK_DIM = 5  # one-hot joint type (revolute, prismatic) + unit target direction


@dataclass(frozen=True)
class ModelSpec:
    """Everything that fixes the network's shape (stored in every checkpoint)."""

    pose_dim: int  # N_DOF of one frame: 9 + actuated joints
    num_frames: int = 1
    pointnet_layers: tuple[int, ...] = (3, 64, 128, 1024, 256)
    cvae_layers: tuple[int, ...] = (256, 512, 256)
    latent_dim: int = 256
    conditions: tuple[str, ...] = ("point",)
    num_points: int = 1024  # points per object cloud
    global_points: int = 1024  # leading (farthest-point ordered) points the global feature pools over

    def __post_init__(self):
        unknown = sorted(set(self.conditions) - set(CONDITIONS))
        if unknown:
            raise ValueError(f"model.conditions: unknown {unknown} (known: {list(CONDITIONS)})")
        if self.num_frames < 1 or self.pose_dim < 10 or self.latent_dim < 1 or not 1 <= self.global_points <= self.num_points:
            raise ValueError(f"bad model shape: {self}")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "ModelSpec":
        d = dict(d)
        for k in ("pointnet_layers", "cvae_layers", "conditions"):
            if k in d:
                d[k] = tuple(d[k])
        return ModelSpec(**d)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers ``sizes[0] -> sizes[1] -> ... -> sizes[-1]``, each followed by a ReLU (the last
    too: a head adds its own output ``nn.Linear``); DexSimple's encoder and decoder, the benchmark
    BC policy's head."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


@dataclass
class Conditions:
    """Condition inputs of a batch (B poses): object index into the point tensor and the optional ones."""

    obj_index: torch.Tensor  # (B,) long
    point_index: torch.Tensor | None = None  # (B,) long, associated point
    key_pose: torch.Tensor | None = None  # (B, pose_dim) normalised key-frame pose (for R/T/theta)
    task: torch.Tensor | None = None  # (B, TASK_DIM) joint type and target direction (articulation)
    extra: dict = field(default_factory=dict)


class DexSimple(nn.Module):
    def __init__(self, spec: ModelSpec):
        super().__init__()
        self.spec = spec
        self.pointnet = PointNet(spec.pointnet_layers)
        d = self.pointnet.feature_dim
        c = d + self._optional_dim()
        x = spec.num_frames * spec.pose_dim
        h = list(spec.cvae_layers)
        self.encoder = mlp([x + c, *h])
        self.enc_mu = nn.Linear(h[-1], spec.latent_dim)
        self.enc_logvar = nn.Linear(h[-1], spec.latent_dim)
        self.decoder = mlp([spec.latent_dim + d + c, *h])
        self.dec_out = nn.Linear(h[-1], x)

    def _optional_dim(self) -> int:
        sizes = {"rotation": 6, "translation": 3, "joints": self.spec.pose_dim - 9,
                 "point": self.pointnet.feature_dim, "task": TASK_DIM}
        return sum(sizes[k] for k in self.spec.conditions)

    def condition(self, points: torch.Tensor, cond: Conditions) -> tuple[torch.Tensor, torch.Tensor]:
        """f_obj per pose (B, d) and the full condition vector c (B, d + optional)."""
        f_all, local, glob = self.pointnet(points, self.spec.global_points)
        f_obj = f_all[cond.obj_index]
        parts = [f_obj]
        for k in self.spec.conditions:
            if k == "point":
                if cond.point_index is None:
                    raise ValueError("this model is conditioned on an associated point: give point_index")
                parts.append(self.pointnet.point_features(points, glob, cond.obj_index, cond.point_index))
                continue
            if k == "task":
                if cond.task is None:
                    raise ValueError("this model is conditioned on the joint type and target direction: give task")
                parts.append(cond.task)
                continue
            if cond.key_pose is None:
                raise ValueError(f"this model is conditioned on the key pose's {k}: give key_pose")
            sl = {"translation": slice(0, 3), "rotation": slice(3, 9), "joints": slice(9, None)}[k]
            parts.append(cond.key_pose[:, sl])
        return f_obj, torch.cat(parts, -1)

    def encode(self, x: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(torch.cat([x.flatten(1), c], -1))
        return self.enc_mu(h), self.enc_logvar(h).clamp(-20.0, 10.0)

    def decode(self, z: torch.Tensor, f_obj: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        out = self.dec_out(self.decoder(torch.cat([z, f_obj, c], -1)))
        return out.reshape(-1, self.spec.num_frames, self.spec.pose_dim)

    def forward(self, points: torch.Tensor, x: torch.Tensor, cond: Conditions, generator=None):
        """Reconstruction of ``x`` (B, F, D): returns (x_hat, mu, logvar)."""
        f_obj, c = self.condition(points, cond)
        mu, logvar = self.encode(x, c)
        eps = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        z = mu + torch.exp(0.5 * logvar) * eps
        return self.decode(z, f_obj, c), mu, logvar

    @torch.no_grad()
    def sample(self, points: torch.Tensor, cond: Conditions, generator=None) -> torch.Tensor:
        """Poses (B, F, D) for the given conditions, z ~ N(0, I)."""
        f_obj, c = self.condition(points, cond)
        z = torch.randn((c.shape[0], self.spec.latent_dim), generator=generator, device=c.device, dtype=c.dtype)
        return self.decode(z, f_obj, c)
