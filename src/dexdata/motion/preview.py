"""A PNG of a few demonstrations: hand spheres and object at key frames (no renderer needed).

Rows are trajectories, columns the start, the pre-grasp, the key pose and the last frame; each panel
is a side view (x-z plane of the world) of the hand's collision spheres (circles of their radius)
and the object's silhouette, with the table top as a line. The object is drawn where it starts,
and in the last column where the simulation left it (when given); the simulated outcome is
written in the row's title.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from dexdata.grasp.hand import HandGeometry  # noqa: E402
from dexdata.io import atomic_path
from dexdata.motion.euler import euler_xyz_matrix  # noqa: E402


def sphere_centres(hand: HandGeometry, frame: np.ndarray, base_rot_world: np.ndarray | None = None) -> np.ndarray:
    """(S, 3) world sphere centres of one frame of drive targets (6 + A,) in the base frame
    ``base_rot_world`` (3, 3) (identity when None)."""
    f = np.asarray(frame, dtype=np.float64)
    base = np.eye(3) if base_rot_world is None else np.asarray(base_rot_world, np.float64)
    rot = torch.tensor(base @ euler_xyz_matrix(f[None, 3:6])[0], dtype=torch.float32)[None]
    pos = torch.tensor((base @ f[:3])[None], dtype=torch.float32)
    q = torch.tensor(f[None, 6:], dtype=torch.float32)
    with torch.no_grad():
        link_pos, link_rot = hand.links(pos, rot, q)
        return hand.spheres_world(link_pos, link_rot)[0].numpy()


def write_preview(hand: HandGeometry, frames: np.ndarray, key_frame: np.ndarray, reach_frames: int,
                  meshes_world: list[trimesh.Trimesh], titles: list[str], out_path: str | Path,
                  end_motion: list[np.ndarray] | None = None, base_quat_wxyz_world: np.ndarray | None = None,
                  ) -> Path:
    """Write the preview of trajectories ``frames`` (N, T, 6 + A) to ``out_path`` (PNG).

    ``end_motion``: per trajectory a (4, 4) world transform taking the object from its start to
    where the simulation left it; the last column then shows it there.
    """
    n = len(frames)
    if n == 0:  # an empty shard set still gets its (honest) preview file
        fig, ax = plt.subplots(figsize=(4, 1.5))
        ax.text(0.5, 0.5, f"{hand.name}: no trajectories (no seed grasp was kept)", ha="center", va="center")
        ax.axis("off")
        with atomic_path(out_path) as tmp:
            fig.savefig(tmp, dpi=80, format="png")
        plt.close(fig)
        return Path(out_path)
    cols = [("start", lambda t: 0), ("pre-grasp", lambda t: reach_frames - 1),
            ("key pose", lambda t: int(key_frame[t])), ("end", lambda t: frames.shape[1] - 1)]
    radii = hand.sphere_radius.numpy()
    from scipy.spatial.transform import Rotation

    bases = (None if base_quat_wxyz_world is None
             else Rotation.from_quat(np.asarray(base_quat_wxyz_world, float)[:, [1, 2, 3, 0]]).as_matrix())
    fig, axes = plt.subplots(n, len(cols), figsize=(3.0 * len(cols), 3.0 * n), squeeze=False)
    for t in range(n):
        for c, (name, pick) in enumerate(cols):
            mesh = meshes_world[t]
            if end_motion is not None and c == len(cols) - 1:
                mesh = mesh.copy()
                mesh.apply_transform(end_motion[t])
            ax = axes[t, c]
            centres = sphere_centres(hand, frames[t, pick(t)], None if bases is None else bases[t])
            xz = np.asarray(mesh.vertices)[:, [0, 2]]
            outline = xz[ConvexHull(xz).vertices]  # the silhouette's outline, counter-clockwise
            ax.fill(outline[:, 0], outline[:, 1], color="tab:orange", alpha=0.5, lw=0)
            ax.add_collection(EllipseCollection(2 * radii, 2 * radii, np.zeros_like(radii), units="xy",
                                                offsets=centres[:, [0, 2]], offset_transform=ax.transData,
                                                facecolors="tab:blue", alpha=0.35, edgecolors="none"))
            lo = np.minimum(centres[:, [0, 2]].min(0), xz.min(0)) - 0.03
            hi = np.maximum(centres[:, [0, 2]].max(0), xz.max(0)) + 0.03
            span = float((hi - lo).max())
            mid = (lo + hi) / 2
            ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
            ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
            ax.axhline(0.0, color="k", lw=1)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{name}, frame {pick(t)}" + (f"\n{titles[t]}" if c == 0 and titles else ""), fontsize=8)
    fig.tight_layout()
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return Path(out_path)
