"""Batched annealing optimiser (DexGraspNet's MALA-like scheme) over many grasps and objects.

Per step, for every grasp independently:

1. step size ``s = step_size * step_decay ** (t // stepsize_period)`` and temperature
   ``T = starting_temperature * temperature_decay ** (t // annealing_period)``;
2. RMSProp-normalised gradient step of the pose (root position, 6D rotation, joints):
   ``ema = mu * g^2 + (1 - mu) * ema``; ``x' = x - s * g / (sqrt(ema) + 1e-6)``;
3. each contact index is resampled with probability ``switch_possibility``;
4. Metropolis acceptance: keep the proposal if ``u < exp((E - E') / T)``, else restore.

Difference from DexGraspNet, on purpose: the RMSProp statistics are per grasp (DexGraspNet
averages squared gradients over the batch), so a grasp's trajectory does not depend on what else
is in its batch: results are the same whatever the shard or batch size. Grasps whose energy or pose
becomes non-finite are frozen at their last good state and reported (``valid`` False).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import torch

from dexdata.grasp.energy import GraspEnergy
from dexdata.params import from_config

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AnnealingParams:
    steps: int = 6000
    step_size: float = 0.005
    stepsize_period: int = 50
    step_decay: float = 0.95
    mu: float = 0.98
    starting_temperature: float = 18.0
    temperature_decay: float = 0.95
    annealing_period: int = 30
    switch_possibility: float = 0.5

    @staticmethod
    def from_config(cfg: dict) -> "AnnealingParams":
        return from_config(AnnealingParams, cfg)


@dataclass
class OptimResult:
    root_pos_world: torch.Tensor  # (B, 3)
    root_rot6d: torch.Tensor  # (B, 6)
    q: torch.Tensor  # (B, A)
    contact_ids: torch.Tensor  # (B, n)
    terms: dict[str, torch.Tensor]  # each (B,), detached, at the final state
    valid: torch.Tensor  # (B,) bool: finite throughout
    energy_history: list[float]  # mean energy of valid grasps, every `log_every` steps
    accept_rate: float


def _evaluate(energy: GraspEnergy, x: torch.Tensor, contact_ids: torch.Tensor, n_pos: int, n_rot: int):
    x = x.detach().requires_grad_(True)
    terms = energy.terms(x[:, :n_pos], x[:, n_pos:n_pos + n_rot], x[:, n_pos + n_rot:], contact_ids)
    (grad,) = torch.autograd.grad(terms["energy"].sum(), x)
    return {k: v.detach() for k, v in terms.items()}, grad.detach()


def optimise(
    energy: GraspEnergy, root_pos_world: torch.Tensor, root_rot6d: torch.Tensor, q: torch.Tensor,
    contact_ids: torch.Tensor, params: AnnealingParams, generator: torch.Generator,
    log_every: int = 100,
) -> OptimResult:
    """Run ``params.steps`` annealing steps from the given start (see the module docstring)."""
    num_candidates = energy.hand.num_contacts
    x = torch.cat([root_pos_world, root_rot6d, q], dim=1).detach()
    n_pos, n_rot = root_pos_world.shape[1], root_rot6d.shape[1]
    ids = contact_ids.clone()
    terms, grad = _evaluate(energy, x, ids, n_pos, n_rot)
    valid = torch.isfinite(terms["energy"]) & torch.isfinite(grad).all(1)
    grad = torch.where(valid[:, None], grad, torch.zeros_like(grad))
    ema = torch.zeros_like(x)
    history: list[float] = []
    accepted_total = 0
    for t in range(params.steps):
        s = params.step_size * params.step_decay ** (t // params.stepsize_period)
        temperature = params.starting_temperature * params.temperature_decay ** (t // params.annealing_period)
        ema = params.mu * grad**2 + (1.0 - params.mu) * ema
        x_new = x - s * grad / (ema.sqrt() + 1e-6)
        switch = torch.rand(ids.shape, generator=generator, device=ids.device) < params.switch_possibility
        random_ids = torch.randint(0, num_candidates, ids.shape, generator=generator, device=ids.device)
        ids_new = torch.where(switch, random_ids, ids)
        terms_new, grad_new = _evaluate(energy, x_new, ids_new, n_pos, n_rot)
        finite = torch.isfinite(terms_new["energy"]) & torch.isfinite(grad_new).all(1) & torch.isfinite(x_new).all(1)
        u = torch.rand(x.shape[0], generator=generator, device=x.device)
        delta = (terms["energy"] - terms_new["energy"]) / temperature
        accept = finite & valid & (u < torch.exp(torch.clamp(delta, max=0.0)))
        accepted_total += int(accept.sum())
        a = accept[:, None]
        x = torch.where(a, x_new, x)
        ids = torch.where(a, ids_new, ids)
        grad = torch.where(a, grad_new, grad)
        terms = {k: torch.where(accept, terms_new[k], v) for k, v in terms.items()}
        # a grasp whose proposal is non-finite keeps its state; one that keeps failing stays frozen
        if log_every and (t % log_every == 0 or t == params.steps - 1):
            e = terms["energy"][valid]
            history.append(float(e.mean()) if e.numel() else float("nan"))
            log.info("step %d/%d: mean energy %.4f, accept %.2f", t, params.steps, history[-1],
                     float(accept.float().mean()))
    n_steps = max(1, params.steps) * x.shape[0]
    return OptimResult(
        root_pos_world=x[:, :n_pos], root_rot6d=x[:, n_pos:n_pos + n_rot], q=x[:, n_pos + n_rot:],
        contact_ids=ids, terms=terms, valid=valid & torch.isfinite(terms["energy"]),
        energy_history=history, accept_rate=accepted_total / n_steps,
    )
