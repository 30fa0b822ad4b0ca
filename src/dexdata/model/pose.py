"""Hand pose <-> the network's vector.

A pose g = (T, R, theta) is written as one row of ``9 + A`` numbers (A actuated joints):

- translation of the hand root in the *object-centred frame* (``_objc``: world axes, origin at the
  object's origin, so the object's resting orientation stays visible to the network through its
  posed point cloud) divided by ``pos_scale_m``;
- the rotation's 6D representation (first two columns of the matrix, Zhou et al. 2019), continuous
  and decoded by Gram-Schmidt;
- each joint mapped linearly from [lower, upper] to [-1, 1].

The normalisation is fixed by the hand's limits and one length, not by dataset statistics, so a
checkpoint decodes the same way whatever data it is later applied to.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dexdata.grasp.hand import rot6d_to_matrix


@dataclass(frozen=True)
class PoseCodec:
    """Encode/decode poses of one hand (``lower``/``upper``: (A,) joint limits, rad)."""

    lower: torch.Tensor
    upper: torch.Tensor
    pos_scale_m: float = 0.05

    @property
    def num_joints(self) -> int:
        return int(self.lower.shape[0])

    @property
    def dim(self) -> int:
        return 9 + self.num_joints

    def encode(self, root_pos_objc_m: torch.Tensor, root_rot: torch.Tensor, q_rad: torch.Tensor) -> torch.Tensor:
        """(..., 3), (..., 3, 3), (..., A) -> (..., 9 + A)."""
        span = (self.upper - self.lower).clamp_min(1e-6)
        q_n = 2.0 * (q_rad - self.lower) / span - 1.0
        return torch.cat([root_pos_objc_m / self.pos_scale_m, root_rot[..., :, 0], root_rot[..., :, 1], q_n], -1)

    def decode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(..., 9 + A) -> root position (..., 3) m (object-centred), rotation (..., 3, 3), joints (..., A) rad.

        Joints are not clamped (the losses and the post-optimisation see the raw prediction)."""
        if x.shape[-1] != self.dim:
            raise ValueError(f"pose vectors have {x.shape[-1]} numbers, this hand needs {self.dim}")
        span = self.upper - self.lower
        pos = x[..., :3] * self.pos_scale_m
        rot = rot6d_to_matrix(x[..., 3:9].reshape(-1, 6)).reshape(*x.shape[:-1], 3, 3)
        q = self.lower + (x[..., 9:] + 1.0) * 0.5 * span
        return pos, rot, q
