"""Task wrench space energy E_tws for the articulation task (Dex1B; Chen et al. 2023's estimator).

Dex1B replaces the force-closure term E_fc by the task wrench space term E_tws of Chen et al.
("Task-Oriented Dexterous Hand Pose Synthesis Using Differentiable Grasp Wrench Boundary
Estimator", IROS 2024, arXiv 2309.13586; TDG below) when the hand must move an articulated part:

    E_arti = E_tws + w_dis E_dis + w_sdf E_sdf + w_j E_j + w_s E_s.

E_tws measures how well the grasp wrench space (GWS: every wrench the contacts can apply) reaches
out along each direction of the task wrench space (TWS: the wrenches the task needs).

Contacts and the grasp wrench space
-----------------------------------
``n`` contacts at ``x_i`` (object frame, m) with the OBJECT's outward unit surface normals
``m_i`` (as in :func:`dexdata.grasp.energy.force_closure`); the hand pushes along the inward
normal ``n_i = -m_i``. Each contact applies a force in its friction cone truncated at unit normal
force (TDG's L-infinity bound: no contact pushes harder than 1)::

    F_i = { f : 0 <= f . n_i <= 1,  |f - (f . n_i) n_i| <= mu (f . n_i) }

and the wrench ``w = (f, p_i x f)`` with the lever ``p_i = (x_i - o) / L``: ``o`` is the reference
point the torques are taken about (``origin_obj``) and ``L`` = ``torque_scale_m`` turns torques
(N m) into the units of force (N), so force and torque directions weigh alike. The GWS is the
Minkowski sum ``W = sum_i G_i F_i`` with ``G_i = [I; [p_i]x]`` (6 x 3).

The boundary estimator (TDG)
----------------------------
For a unit wrench direction ``t = (t_f, t_tau)`` the support point ``q_W(t) = argmax_{w in W} t . w``
(the GWS boundary point whose outward normal is ``t``) splits over the contacts::

    q_W(t) = sum_i G_i q_F(v_i, n_i),    v_i = G_i^T t = t_f + t_tau x p_i.

``q_F`` depends only on the direction of ``v``. With ``v^ = v / |v|``, ``c = v^ . n`` (the cosine of
its angle to the normal), ``v_perp = v^ - c n``, ``s = |v_perp|`` and the cone half-angle
``alpha = atan(mu)``, TDG's continuous choice is::

    c >= cos(alpha)   (v^ inside the cone):  q_F = n + v_perp / c              (the point of the unit
                                             base disc on the ray along v; the exact argmax is the rim
                                             point facing v, which jumps as v_perp turns through 0)
    0 <= c < cos(alpha):                     q_F = n + mu v_perp / s           (exact: that rim point)
    c < 0   (v^ behind the contact):         q_F = (s n + mu v_perp) / (s - 2 mu c)
                                             (the rim point scaled by s / (s - 2 mu c), from 1 at
                                             c = 0 down to 0 at v^ = -n; the exact argmax drops to
                                             the zero force at c = -mu s)

``q_F`` is continuous in ``v^``, always a feasible force (inside ``F_i``) and exact in the middle
region, so the estimated support value ``t . q_W(t)`` never exceeds the exact support function
``h_W(t) = sum_i |v_i| max(0, c_i + mu s_i)`` and equals it when every contact is in the middle
region. When ``v_i = 0`` (the contact's wrenches are all orthogonal to ``t``) ``q_F = n_i``.
A contact's ``q_F`` needs no tangent basis: everything is computed in the object frame, which
keeps it differentiable in the normals too (TDG builds a contact frame; the values are the same).

The energy
----------
::

    E_tws = (1 / K) sum_k (1 - cos angle(q_W(t_k), t_k))        in [0, 2], unitless

TDG's cosine-distance task energy. It is 0 when the boundary point of every target direction lies
on the target ray (the GWS reaches out along each target), 1 when it is perpendicular and tends
to 2 when the hand can only push the opposite way. A zero support point (no contact can
contribute) counts as perpendicular (1). On the unit tests' door (0.5 m wide, 32 revolute
targets, defaults): three contacts pushing it open near the free edge give 0.06, three on the
hinge line 0.71 (forces where a torque is asked; the pure-torque target alone gives 0.88, the
tilted targets' force parts bring the mean down), three pushing it closed 1.86. It measures
directions, not magnitudes: two contacts pulling along the target score like ten, and a pinch
that pulls a drawer handle by friction alone scores close to a hook behind it (0.18 vs 0.00 at
mu = 0.5). No scale factor is applied (BODex multiplies by 10 or 100 before adding the other
terms): weight it like E_fc.

Target wrench spaces (Dex1B, articulation task)
-----------------------------------------------
``target_wrenches`` samples ``K`` unit directions in the same scaled wrench space ``(f, tau / L)``,
torques about ``origin_obj``, from a fan of half-angle ``beta`` around a centre direction ``c``:
the first target is ``c`` itself, the others are ``cos(theta) c + sin(theta) e`` with
``cos(theta)`` uniform in ``[cos(beta), 1]`` and ``e`` a random unit direction orthogonal to ``c``
(TDG models a TWS as such a 6-D "hyper-fan").

- revolute (and continuous): "a torque aligned with the joint axis and arbitrary forces". Centre
  ``c = (0, s a)`` (``s`` = ``opening_sign``, ``a`` the unit axis): the torque that opens the part,
  about the axis line. "Arbitrary forces" is read as: the task tolerates any force riding on that
  torque (the hinge takes the forces up), so ``e = (d, 0)`` with ``d`` uniform on the unit sphere
  of forces, tilted by up to ``beta`` = ``force_tilt_deg`` = 30 degrees (the paper gives no angle;
  it is the prismatic cone's). Every target keeps a torque ``cos(theta) >= cos(beta)`` along ``s a``
  and no torque off the axis. Sampling the tilted directions, rather than only the pure torque,
  asks for a grasp that can twist the part while pushing or pulling it a little any way (joint
  friction, the hand following the arc), i.e. one that holds the part instead of poking it;
  keeping the tilt below 90 degrees keeps the torque in every target, so contacts that can only
  push (no torque) never score well.
- prismatic: "forces sampled from a 30 degree cone aligned with the joint axis and zero torque".
  Centre ``c = (s a, 0)``, ``e = (u, 0)`` with ``u`` a unit direction orthogonal to ``a``, uniform
  on the circle, and ``beta`` = ``cone_deg`` = 30 degrees: forces uniform on the 30 degree spherical
  cap around the opening direction, torque zero.

The reference point ``o`` matters because targets have no torque off the axis (revolute) or none
at all (prismatic) about it, so any such torque of the support point counts against the grasp:
pass a point on the joint axis near the hand for a revolute joint (e.g. the projection of the
handle point onto the axis line; articulation.json's ``origin_obj_m`` is on the axis but may be far
from the handle) and the handle point (``handle_pos_obj_m``) for a prismatic joint.

Constants and why
-----------------
- ``MU`` = 0.5: half the friction 1.0 the simulator checks use (physics/sapien/grasp_test.py,
  physics/sapien/rollout.py, Q1's mu), so a synthesised pose does not count on all of it; inside TDG's
  (0, 1] range.
- ``TORQUE_SCALE_M`` = 0.1 m: the Q1 metric's 1 / TORQUE_SCALE_PER_M (a typical object radius);
  TDG divides by the object's bounding-box length instead. Pass the moving part's size (e.g. the
  distance from the axis to its far edge), a float or one per grasp, when it is known.
- ``CONE_DEG`` = 30 degrees: the paper's prismatic cone. ``FORCE_TILT_DEG`` = 30 degrees: see above.
- ``cone_edges``: ``None`` (default) is TDG's circular cone above. An integer ``k >= 3`` uses the
  ``k``-edge pyramid of :mod:`dexdata.metrics.q1` (edges ``n + mu (cos t_j u + sin t_j v)``, same
  tangent basis) and its exact support point (the best edge, or zero when every edge points
  away): piecewise constant in the direction, so the gradient flows only through the levers
  (the points); kept for cross-checks against Q1-style cones.

Source and changes
------------------
TDG's public estimator (``TDGEnergy.GWS`` / ``forward`` in JYChen18/BODex and DexGraspBench)
computes ``q_F`` in a contact frame with the three regions above, sums ``G_i q_F`` and returns the
mean ``1 - cos`` over target directions; its shipped TWS is the force-closure one (1000 pure force
directions). Changes here: targets are the Dex1B articulation TWS above; the cone support is
written frame-free with safe denominators (finite gradients everywhere, also at ``v_perp = 0``
and ``v = 0``); normals enter as the object's outward normals; torques are scaled by ``L`` rather
than the object's bounding-box length; TDG's optional contact-density weighting is not used (every
contact has the same unit bound); no energy scale factor. The Dex1B authors' exact settings
(friction, scale, sample counts) are not published.

Frames, shapes, gradients
-------------------------
Everything is in the object frame. Batched over ``B`` grasps, no Python loop over them; memory is
``B x K x n x 3`` (``x k`` edges with ``cone_edges``). Differentiable in the points; with the
circular cone also in the normals (detach them, as GraspEnergy does for E_fc, to treat them as the
step's constants). Inputs are checked (one device sync): non-finite values, wrong shapes, zero
normals or targets, and bad parameters raise ``ValueError``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

MU = 0.5
TORQUE_SCALE_M = 0.1
CONE_DEG = 30.0
FORCE_TILT_DEG = 30.0
REVOLUTE_TYPES = ("revolute", "continuous")
PRISMATIC_TYPES = ("prismatic",)
JOINT_TYPES = REVOLUTE_TYPES + PRISMATIC_TYPES
_EPS = 1e-12


# ---------------------------------------------------------------------------------------------
# target wrench space
# ---------------------------------------------------------------------------------------------


def _vec3(x, name: str) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite values: {a.tolist()}")
    return a


def _perpendicular_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) that complete the unit vector ``a`` to a right-handed orthonormal frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def target_wrenches(joint_type: str, axis_obj, origin_obj, opening_sign: float, num_samples: int,
                    cone_deg: float = CONE_DEG, force_tilt_deg: float = FORCE_TILT_DEG,
                    rng: np.random.Generator | int = 0, dtype: torch.dtype = torch.float32,
                    device: torch.device | str | None = None) -> torch.Tensor:
    """(K, 6) unit target wrench directions ``(force, torque / L)`` (object frame) of a joint's TWS.

    Args:
        joint_type: ``"revolute"`` / ``"continuous"`` (a torque along ``opening_sign * axis`` tilted
            by up to ``force_tilt_deg`` towards arbitrary forces) or ``"prismatic"`` (forces in the
            ``cone_deg`` cone around ``opening_sign * axis``, zero torque). See the module docstring.
        axis_obj: (3,) the joint axis, object frame (normalised here; must not be zero).
        origin_obj: (3,) the point the targets' torques are about: a point on the axis (revolute) or
            the handle point (prismatic). Only checked here: the directions do not depend on it,
            but pass the same point to :func:`task_wrench_energy`.
        opening_sign: +1 or -1, the direction along / about the axis that opens the part
            (articulation.json's ``opening_sign``).
        num_samples: K >= 1; the first target is the fan's centre (the pure opening torque or the
            pull along the axis), the other K - 1 are random in the fan.
        cone_deg: the prismatic cone's half-angle in degrees, [0, 90).
        force_tilt_deg: the revolute force tilt's half-angle in degrees, [0, 90).
        rng: a numpy Generator or a seed (deterministic for a given seed).
        dtype, device: of the returned tensor.
    """
    if joint_type not in JOINT_TYPES:
        raise ValueError(f"unknown joint type {joint_type!r} (known: {list(JOINT_TYPES)})")
    axis = _vec3(axis_obj, "axis_obj")
    _vec3(origin_obj, "origin_obj")
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise ValueError(f"axis_obj is zero ({axis.tolist()}); a joint axis needs a direction")
    if opening_sign not in (1, -1):
        raise ValueError(f"opening_sign must be +1 or -1, got {opening_sign!r}")
    if isinstance(num_samples, bool) or int(num_samples) != num_samples or num_samples < 1:
        raise ValueError(f"num_samples must be a positive integer, got {num_samples!r}")
    prismatic = joint_type in PRISMATIC_TYPES
    beta_deg = float(cone_deg if prismatic else force_tilt_deg)
    name = "cone_deg" if prismatic else "force_tilt_deg"
    if not (math.isfinite(beta_deg) and 0.0 <= beta_deg < 90.0):
        raise ValueError(f"{name} must be in [0, 90) degrees, got {beta_deg}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    a = float(opening_sign) * axis / norm
    m = int(num_samples) - 1
    cos_t = rng.uniform(math.cos(math.radians(beta_deg)), 1.0, m)
    sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, None))
    centre = np.zeros(6)
    tilt = np.zeros((m, 6))
    if prismatic:
        centre[:3] = a
        u, v = _perpendicular_basis(a)
        phi = rng.uniform(0.0, 2.0 * np.pi, m)
        tilt[:, :3] = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    else:
        centre[3:] = a
        d = rng.standard_normal((m, 3))
        dn = np.linalg.norm(d, axis=1, keepdims=True)
        tilt[:, :3] = np.where(dn > 1e-12, d / np.maximum(dn, 1e-12), a)  # a: any unit force
    out = np.concatenate([centre[None], cos_t[:, None] * centre + sin_t[:, None] * tilt], axis=0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return torch.as_tensor(out, dtype=dtype, device=device)


# ---------------------------------------------------------------------------------------------
# grasp wrench space boundary estimator
# ---------------------------------------------------------------------------------------------


def cone_support_circular(v: torch.Tensor, inward_normals: torch.Tensor, mu: float = MU) -> torch.Tensor:
    """(..., 3) TDG's boundary force ``q_F`` of the unit-bounded circular cone for directions v.

    ``v`` (..., 3) and the unit ``inward_normals`` (..., 3) broadcast; only ``v``'s direction
    counts. The force has normal component <= 1 (unitless). See the module docstring.
    """
    n = inward_normals
    vhat = v / v.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    c = (vhat * n).sum(-1, keepdim=True)
    perp = vhat - c * n
    s = perp.norm(dim=-1, keepdim=True)
    cos_alpha = 1.0 / math.sqrt(1.0 + mu * mu)
    inside = n + perp / c.clamp_min(0.5 * cos_alpha)
    rim = n + mu * perp / s.clamp_min(_EPS)
    behind = (s * n + mu * perp) / (s - 2.0 * mu * c.clamp_max(0.0)).clamp_min(_EPS)
    return torch.where(c >= cos_alpha, inside, torch.where(c >= 0.0, rim, behind))


def _tangent_basis(n: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit tangents (..., 3) ``u = n x h / |n x h|``, ``v = n x u`` as metrics/q1.py builds them."""
    ex = torch.tensor([1.0, 0.0, 0.0], dtype=n.dtype, device=n.device)
    ey = torch.tensor([0.0, 1.0, 0.0], dtype=n.dtype, device=n.device)
    helper = torch.where(n[..., :1].abs() < 0.9, ex, ey)
    u = torch.linalg.cross(n, helper)
    u = u / u.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    return u, torch.linalg.cross(n, u)


def cone_support_pyramid(v: torch.Tensor, inward_normals: torch.Tensor, mu: float = MU,
                         edges: int = 8) -> torch.Tensor:
    """(..., 3) exact support force of the ``edges``-edge unit-bounded pyramid for directions v.

    The edge ``n + mu (cos t_j u + sin t_j v)`` (``t_j = 2 pi j / edges``, metrics/q1.py's basis)
    with the largest ``v . e_j``, or zero when none is positive. Piecewise constant in ``v``.
    """
    n = inward_normals
    u, w = _tangent_basis(n)
    t = 2.0 * math.pi * torch.arange(edges, dtype=n.dtype, device=n.device) / edges
    e = n[..., None, :] + mu * (torch.cos(t)[:, None] * u[..., None, :] + torch.sin(t)[:, None] * w[..., None, :])
    score = (v[..., None, :] * e).sum(-1)  # (..., edges)
    best, idx = score.max(dim=-1)
    e = e.expand(*score.shape, 3)
    f = torch.gather(e, -2, idx[..., None, None].expand(*idx.shape, 1, 3)).squeeze(-2)
    return torch.where(best[..., None] > 0.0, f, torch.zeros_like(f))


def _prepare(points_obj, normals_obj, targets, origin_obj, mu, cone_edges, torque_scale_m):
    """Checked tensors: points, unit inward normals, unit targets (Bt, K, 6), origin (B, 3), L."""
    for name, x in (("points_obj", points_obj), ("normals_obj", normals_obj), ("targets", targets),
                    ("origin_obj", origin_obj)):
        if not isinstance(x, torch.Tensor):
            raise ValueError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if points_obj.dim() != 3 or points_obj.shape[-1] != 3 or points_obj.shape[1] < 1:
        raise ValueError(f"points_obj must have shape (B, n, 3) with n >= 1, got {tuple(points_obj.shape)}")
    if not points_obj.is_floating_point():
        raise ValueError(f"points_obj must be floating point, got {points_obj.dtype}")
    if normals_obj.shape != points_obj.shape:
        raise ValueError(f"normals_obj {tuple(normals_obj.shape)} must match points_obj {tuple(points_obj.shape)}")
    b = points_obj.shape[0]
    dt, dev = points_obj.dtype, points_obj.device
    if targets.dim() == 2:
        targets = targets[None]
    if targets.dim() != 3 or targets.shape[-1] != 6 or targets.shape[0] not in (1, b) or targets.shape[1] < 1:
        raise ValueError(f"targets must have shape (B or 1, K, 6) with K >= 1 (B = {b}), got {tuple(targets.shape)}")
    if origin_obj.shape == (3,):
        origin_obj = origin_obj.expand(b, 3)
    if origin_obj.shape != (b, 3):
        raise ValueError(f"origin_obj must have shape (B, 3) = ({b}, 3), got {tuple(origin_obj.shape)}")
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu > 0):
        raise ValueError(f"mu must be a positive finite number, got {mu!r}")
    if cone_edges is not None and (isinstance(cone_edges, bool) or not isinstance(cone_edges, int) or cone_edges < 3):
        raise ValueError(f"cone_edges must be None (circular cone) or an integer >= 3, got {cone_edges!r}")
    if isinstance(torque_scale_m, torch.Tensor):
        scale = torque_scale_m.to(device=dev, dtype=dt)
        if scale.dim() == 0:
            scale = scale.expand(b)
        if scale.shape != (b,):
            raise ValueError(f"torque_scale_m must be a number or have shape (B,) = ({b},), got {tuple(scale.shape)}")
    elif isinstance(torque_scale_m, (int, float)) and not isinstance(torque_scale_m, bool):
        scale = torch.full((b,), float(torque_scale_m), dtype=dt, device=dev)
    else:
        raise ValueError(f"torque_scale_m must be a number or a (B,) tensor, got {type(torque_scale_m).__name__}")
    targets = targets.to(device=dev, dtype=dt)
    origin_obj = origin_obj.to(device=dev, dtype=dt)
    normals_obj = normals_obj.to(device=dev, dtype=dt)

    nn = normals_obj.detach().norm(dim=-1)
    tn = targets.detach().norm(dim=-1)
    checks = torch.stack([
        torch.isfinite(points_obj.detach()).all(), torch.isfinite(normals_obj.detach()).all(),
        torch.isfinite(targets.detach()).all(), torch.isfinite(origin_obj.detach()).all(),
        torch.isfinite(scale.detach()).all() & (scale.detach() > 0).all(),
        (nn > 1e-9).all(), (tn > 1e-9).all(),
    ]).cpu().tolist()
    messages = ("points_obj has non-finite values (NaN or inf)", "normals_obj has non-finite values (NaN or inf)",
                "targets have non-finite values (NaN or inf)", "origin_obj has non-finite values (NaN or inf)",
                "torque_scale_m must be positive and finite", "normals_obj has a zero-length normal",
                "targets have a zero-length wrench direction")
    bad = [msg for ok, msg in zip(checks, messages) if not ok]
    if bad:
        raise ValueError("; ".join(bad))
    inward = -normals_obj / normals_obj.norm(dim=-1, keepdim=True)
    return points_obj, inward, targets / targets.norm(dim=-1, keepdim=True), origin_obj, scale


def _support_points(pts, inward, t, origin, scale, mu, cone_edges) -> torch.Tensor:
    """(B, K, 6) ``q_W(t)`` from checked inputs (see :func:`gws_support_points`)."""
    p = (pts - origin[:, None]) / scale[:, None, None]  # (B, n, 3) levers in units of L
    v = t[:, :, None, :3] + torch.linalg.cross(t[:, :, None, 3:], p[:, None])  # G_i^T t: (B, K, n, 3)
    if cone_edges is None:
        f = cone_support_circular(v, inward[:, None], mu)
    else:
        f = cone_support_pyramid(v, inward[:, None], mu, cone_edges)
    force = f.sum(2)
    torque = torch.linalg.cross(p[:, None], f).sum(2)
    return torch.cat([force, torque], dim=-1)


def gws_support_points(points_obj: torch.Tensor, normals_obj: torch.Tensor, targets: torch.Tensor,
                       origin_obj: torch.Tensor, mu: float = MU, cone_edges: int | None = None,
                       torque_scale_m: float | torch.Tensor = TORQUE_SCALE_M) -> torch.Tensor:
    """(B, K, 6) the estimated GWS boundary point ``q_W(t_k)`` (force, torque / L) per target.

    Args:
        points_obj: (B, n, 3) contact points, object frame, m.
        normals_obj: (B, n, 3) the object's OUTWARD unit normals at the contacts (the hand pushes
            along their negatives), object frame.
        targets: (B or 1, K, 6) target wrench directions (force, torque / L), torques about
            ``origin_obj``; normalised here. (K, 6) is taken as (1, K, 6).
        origin_obj: (B, 3) (or (3,)) the point torques are taken about, object frame, m.
        mu: friction coefficient of the circular (default) or pyramidal cone.
        cone_edges: None for TDG's circular cone, or k >= 3 for the k-edge pyramid.
        torque_scale_m: L (m), a number or (B,): torques are divided by it.
    """
    return _support_points(*_prepare(points_obj, normals_obj, targets, origin_obj, mu, cone_edges, torque_scale_m),
                           mu, cone_edges)


def task_wrench_energy(points_obj: torch.Tensor, normals_obj: torch.Tensor, targets: torch.Tensor,
                       origin_obj: torch.Tensor, mu: float = MU, cone_edges: int | None = None,
                       torque_scale_m: float | torch.Tensor = TORQUE_SCALE_M) -> torch.Tensor:
    """E_tws (B,) in [0, 2]: the mean over targets of 1 - cos(q_W(t_k), t_k).

    Arguments as :func:`gws_support_points` (points (B, n, 3) m and the object's outward normals
    (B, n, 3), object frame; targets (B or 1, K, 6) from :func:`target_wrenches`; origin (B, 3)).
    Differentiable in the points (and, with the circular cone, the normals).
    """
    pts, inward, t, origin, scale = _prepare(points_obj, normals_obj, targets, origin_obj, mu, cone_edges,
                                             torque_scale_m)
    w = _support_points(pts, inward, t, origin, scale, mu, cone_edges)
    cos = (w * t).sum(-1) / w.norm(dim=-1).clamp_min(_EPS)
    return (1.0 - cos).mean(-1)
