"""Pictures and Markdown reports of a hand's collision-sphere fit.

The picture shows three orthographic views (front = x-z, side = y-z, top = x-y of the given
frame, normally the world/hand-root frame) with the link triangles drawn as light grey polygons
(subsampled) and each sphere as a translucent disc of its true radius (the orthographic image of
a ball is a disc of the same radius), coloured per link.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import trimesh  # noqa: E402
from matplotlib.collections import EllipseCollection, PolyCollection  # noqa: E402

from dexdata.hands.spheres import COVERAGE_TARGET, OVERSHOOT_TARGET_M  # noqa: E402

_VIEWS = (("front (x-z)", 0, 2), ("side (y-z)", 1, 2), ("top (x-y)", 0, 1))
_MAX_TRIANGLES = 6000  # over all links, per view


def _spheres_arrays(
    spheres_world: pd.DataFrame | tuple[np.ndarray, np.ndarray, Sequence[str]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(spheres_world, pd.DataFrame):
        need = ["link", "center_x_m", "center_y_m", "center_z_m", "radius_m"]
        missing = [c for c in need if c not in spheres_world.columns]
        if missing:
            raise ValueError(f"plot_hand_spheres: spheres table lacks columns {missing}")
        c = spheres_world[["center_x_m", "center_y_m", "center_z_m"]].to_numpy(float)
        return c, spheres_world["radius_m"].to_numpy(float), spheres_world["link"].astype(str).to_numpy()
    centers, radii, links = spheres_world
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    names = np.asarray([str(x) for x in links])
    if not (len(c) == len(r) == len(names)):
        raise ValueError(
            f"plot_hand_spheres: {len(c)} centres, {len(r)} radii and {len(names)} link names"
        )
    return c, r, names


def plot_hand_spheres(
    link_meshes_world: Mapping[str, trimesh.Trimesh | None],
    spheres_world: pd.DataFrame | tuple[np.ndarray, np.ndarray, Sequence[str]],
    path_png: str | Path,
    title: str,
    *,
    seed: int = 0,
) -> Path:
    """Write a PNG of the spheres over the link meshes, both in one common (world) frame.

    Args:
        link_meshes_world: link name -> mesh posed in the common frame (None/empty skipped).
        spheres_world: a table with columns ``link, center_x_m, center_y_m, center_z_m,
            radius_m`` or a tuple ``(centers (K, 3), radii (K,), link names (K,))``.
        path_png: output file (parent folders are created).
        title: figure title.
        seed: seed of the triangle subsampling (the picture only).

    Returns:
        the path written.
    """
    centers, radii, names = _spheres_arrays(spheres_world)
    link_order = list(dict.fromkeys([*link_meshes_world.keys(), *names.tolist()]))
    cmap = plt.get_cmap("tab20")
    colour = {k: cmap(i % 20) for i, k in enumerate(link_order)}

    tris = [
        np.asarray(m.triangles, dtype=float)
        for m in link_meshes_world.values()
        if m is not None and len(m.faces)
    ]
    tri = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
    if len(tri) > _MAX_TRIANGLES:
        # keep the largest triangles preferentially (they carry the silhouette), then random ones
        rng = np.random.default_rng(seed)
        area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        p = area / area.sum() if area.sum() > 0 else None
        tri = tri[rng.choice(len(tri), size=_MAX_TRIANGLES, replace=False, p=p)]

    pts = [tri.reshape(-1, 3)] if len(tri) else []
    if len(centers):
        pts += [centers - radii[:, None], centers + radii[:, None]]
    allp = np.concatenate(pts) if pts else np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.05 * float(np.max(hi - lo) + 1e-6)

    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4), dpi=110)
    for ax, (label, i, j) in zip(axes, _VIEWS):
        if len(tri):
            ax.add_collection(
                PolyCollection(
                    tri[:, :, [i, j]],
                    facecolors=(0.6, 0.6, 0.6, 0.08),
                    edgecolors=(0.4, 0.4, 0.4, 0.12),
                    linewidths=0.2,
                )
            )
        if len(centers):
            ax.add_collection(
                EllipseCollection(
                    2 * radii,
                    2 * radii,
                    np.zeros(len(radii)),
                    units="xy",
                    offsets=centers[:, [i, j]],
                    offset_transform=ax.transData,
                    facecolors=[(*colour[n][:3], 0.25) for n in names],
                    edgecolors=[(*colour[n][:3], 0.9) for n in names],
                    linewidths=0.6,
                )
            )
        ax.set_xlim(lo[i] - pad, hi[i] + pad)
        ax.set_ylim(lo[j] - pad, hi[j] + pad)
        ax.set_aspect("equal")
        ax.set_title(label)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.grid(True, lw=0.3, alpha=0.5)
    shown = [k for k in link_order if k in set(names.tolist())]
    if shown:
        handles = [plt.Line2D([], [], ls="", marker="o", color=colour[k], label=k) for k in shown]
        fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=7,
                   frameon=False)
    fig.suptitle(f"{title}  ({len(radii)} spheres, {len(link_meshes_world)} links)")
    fig.tight_layout(rect=(0, 0.08 if shown else 0, 1, 0.95))
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    plt.close(fig)
    return path


def _fmt(x: float, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x * scale:.{digits}f}"


def write_fit_report_md(
    report_df: pd.DataFrame, path_md: str | Path, hand_name: str,
    coverage_target: float = COVERAGE_TARGET, tol_m: float = OVERSHOOT_TARGET_M,
) -> Path:
    """Write a Markdown report: one table row per link, then a summary.

    ``report_df`` is the report of :func:`dexdata.hands.spheres.fit_hand_spheres` (columns link,
    n_spheres, coverage, overshoot_p95_m, overshoot_max_m, meets_target). Returns the path.
    """
    need = ["link", "n_spheres", "coverage", "overshoot_p95_m", "overshoot_max_m", "meets_target"]
    missing = [c for c in need if c not in report_df.columns]
    if missing:
        raise ValueError(f"write_fit_report_md: report lacks columns {missing}")
    lines = [
        f"# Collision-sphere fit: {hand_name}",
        "",
        f"Targets: coverage >= {coverage_target:.2f} (surface within {tol_m * 1e3:g} mm of the sphere union), "
        f"overshoot p95 <= {tol_m * 1e3:.1f} mm.",
        "",
        "| link | spheres | coverage | overshoot p95 [mm] | overshoot max [mm] | meets target |",
        "|---|---:|---:|---:|---:|:---:|",
    ]
    for row in report_df.itertuples(index=False):
        lines.append(
            f"| {row.link} | {int(row.n_spheres)} | {_fmt(row.coverage)} | "
            f"{_fmt(row.overshoot_p95_m, 1e3, 2)} | {_fmt(row.overshoot_max_m, 1e3, 2)} | "
            f"{'yes' if bool(row.meets_target) else 'no'} |"
        )
    fitted = report_df[report_df["n_spheres"] > 0]
    missed_fitted = [
        k for k in fitted.loc[~fitted["meets_target"].astype(bool), "link"].astype(str)
    ]
    empty = report_df.loc[report_df["n_spheres"] == 0, "link"].astype(str).tolist()
    lines += [
        "",
        "## Summary",
        "",
        f"- links: {len(report_df)} ({len(fitted)} with spheres, {len(empty)} without geometry)",
        f"- spheres: {int(report_df['n_spheres'].sum())}",
        f"- min coverage: {_fmt(fitted['coverage'].min() if len(fitted) else np.nan)}",
        f"- max overshoot p95: "
        f"{_fmt(fitted['overshoot_p95_m'].max() if len(fitted) else np.nan, 1e3, 2)} mm",
        f"- max overshoot: "
        f"{_fmt(fitted['overshoot_max_m'].max() if len(fitted) else np.nan, 1e3, 2)} mm",
        f"- links missing the target: {', '.join(missed_fitted) if missed_fitted else 'none'}",
    ]
    if empty:
        lines.append(f"- links without geometry (no spheres): {', '.join(empty)}")
    path = Path(path_md)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
