"""PointNet encoder (Qi et al. 2017) with the paper's layer sizes (3, 64, 128, 1024, 256).

A shared per-point MLP 3 -> 64 -> 128 -> 1024, max-pooled over the points, gives the global
vector; a linear layer maps it to ``f_obj`` (256). The per-point feature ``f_p`` (256) of point p is
a linear map of [p's 128-d feature, the 1024-d global vector] (the segmentation variant of PointNet),
so it knows both the point's neighbourhood in feature space and the whole object. ``f_p`` is only
computed for the points asked for (the debias condition needs one point per pose), not all 1024.

The input is (x, y, z), or (x, y, z, part label) for articulated objects (``layers[0]`` = 4: the
label is 1 on the moving part, 0 on the base; :class:`dexdata.grasp.articulation.ArticulatedCloud`).

``global_points`` (default: all) pools the global vector over the first that many points only.
Object clouds are stored in farthest-point order (:func:`dexdata.assets.stage.farthest_point_sample`),
so their first K points are an even K-point subsample; the 128 -> 1024 layer is the cost of the
encoder, and a CPU configuration pools over 256 points to train 4x faster. ``f_p`` exists for
every point.
"""

from __future__ import annotations

import torch
from torch import nn


class PointNet(nn.Module):
    def __init__(self, layers: tuple[int, ...] = (3, 64, 128, 1024, 256)):
        super().__init__()
        if len(layers) != 5 or layers[0] not in (3, 4):
            raise ValueError(f"PointNet layers must be (3 or 4, a, b, c, d), got {tuple(layers)}")
        c_in, h1, h2, h3, out = layers
        self.in_channels = c_in
        self.local = nn.Sequential(nn.Linear(c_in, h1), nn.ReLU(), nn.Linear(h1, h2), nn.ReLU())
        self.lift = nn.Sequential(nn.Linear(h2, h3), nn.ReLU())
        self.obj_head = nn.Linear(h3, out)
        self.point_head = nn.Linear(h2 + h3, out)
        self.feature_dim = out

    def forward(self, points: torch.Tensor, global_points: int | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``points`` (O, N, C) -> f_obj (O, d), local features of the pooled points (O, K, h2),
        global vectors (O, h3)."""
        if points.dim() != 3 or points.shape[-1] != self.in_channels:
            raise ValueError(f"PointNet expects (objects, points, {self.in_channels}), got {tuple(points.shape)}")
        local = self.local(points[:, :global_points] if global_points else points)
        glob = self.lift(local).amax(dim=1)
        return self.obj_head(glob), local, glob

    def point_features(self, points: torch.Tensor, glob: torch.Tensor, obj_index: torch.Tensor,
                       point_index: torch.Tensor) -> torch.Tensor:
        """f_p (B, d) of point ``point_index[b]`` of object ``obj_index[b]`` (``points`` (O, N, 3),
        ``glob`` (O, h3) from :meth:`forward`). The per-point MLP runs on the B asked-for points
        only: it is pointwise, so this equals indexing the features of every point."""
        local = self.local(points[obj_index, point_index])
        return self.point_head(torch.cat([local, glob[obj_index]], -1))
