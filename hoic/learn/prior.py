"""The actor's pull towards the reference: a residual policy whose mean is drawn to the zero residual.

The action is a residual around the reference (PD targets = reference + residual, Eq. 3), so the
zero action *is* a policy: it follows the (contact-aware) reference under the base object
controller. At the demo budget (about 0.4 % of the paper's samples) PPO's policy-gradient estimate
from a 0.03-std Gaussian is mostly noise; Adam turns noise into steps of the learning rate, and the
mean residual random-walks away from the reference, where nothing in the reward asked it to go
(docs/benchmarks.md, "The learned residual against the zero residual"). A prior on the residual,
beta * mean_batch ||mu(s)||^2 added to the actor's loss, gives every update a deterministic
restoring gradient; the mean leaves 0 only where the advantages push it consistently (the
Gaussian-prior / weight-decay-in-output-space reading of the KL-to-reference regulariser of RL
fine-tuning).

Written here because rsl-rl 5.5.1's PPO has no extra actor-loss hook (its ``update`` sums a fixed
set of terms): the actor's Gaussian is updated with its mean passed through an identity whose
backward adds the prior's gradient, so rsl-rl's update, optimiser, clipping and export are used unchanged.
"""

from __future__ import annotations

import torch
from rsl_rl.models import MLPModel


class _AddPriorGradient(torch.autograd.Function):
    """Identity forward; backward adds d/dmu of ``coef * mean_batch ||mu[:, :dims]||^2`` to the
    incoming gradient (mu: (B, A), the Gaussian's mean)."""

    @staticmethod
    def forward(ctx, mu: torch.Tensor, coef: float, dims: int) -> torch.Tensor:  # noqa: D102
        ctx.save_for_backward(mu)
        ctx.coef, ctx.dims = coef, dims
        return mu.view_as(mu)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):  # noqa: D102
        (mu,) = ctx.saved_tensors
        pull = torch.zeros_like(mu)
        pull[..., : ctx.dims] = (2.0 * ctx.coef / mu.shape[0]) * mu[..., : ctx.dims]
        return grad + pull, None, None


class ResidualPriorMLPModel(MLPModel):
    """rsl-rl's ``MLPModel`` (the actor) with the residual prior on its mean.

    ``residual_prior``: beta (config ``train.network.residual_prior``; 0 = plain ``MLPModel``);
    ``residual_prior_dims``: the leading action dims it pulls (None = all): the hand's PD residuals.
    The compensation wrench after them is left free: with the base object controller off (an
    ablation) it is the whole wrench on the object, not a residual around a reference. The prior
    acts only where gradients flow (PPO's update); rollouts and the exported policy are
    ``MLPModel``'s own."""

    def __init__(self, *args, residual_prior: float = 0.0, residual_prior_dims: int | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.residual_prior = float(residual_prior)
        self.residual_prior_dims = residual_prior_dims
        if self.residual_prior < 0:
            raise ValueError(f"residual_prior must be >= 0, got {self.residual_prior}")
        if self.residual_prior > 0 and self.distribution is not None:
            # the Gaussian's mean is the MLP output it is updated with (its std is its own
            # parameter); wrapping the instance's ``update`` leaves the MLP, the state dict and
            # the exported (deterministic) policy exactly rsl-rl's
            update = self.distribution.update
            self.distribution.update = lambda mlp_output: update(self._pull(mlp_output))

    def _pull(self, mu: torch.Tensor) -> torch.Tensor:
        if not torch.is_grad_enabled() or not mu.requires_grad:  # rollouts: no gradient, no pull
            return mu
        dims = mu.shape[-1] if self.residual_prior_dims is None else int(self.residual_prior_dims)
        return _AddPriorGradient.apply(mu, self.residual_prior, dims)
