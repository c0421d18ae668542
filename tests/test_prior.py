"""The actor's residual prior (hoic/learn/prior.py): PPO's actor gradient plus exactly the gradient of
beta * mean ||mu||^2, and nothing else changed (rollouts, state dict, the exported policy)."""

from __future__ import annotations

import copy

import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from hoic.learn.prior import ResidualPriorMLPModel

GROUPS = {"actor": ["policy"]}
DIST = {"class_name": "rsl_rl.modules:GaussianDistribution", "init_std": 0.03, "std_type": "log"}


def residual_prior_loss(mu, beta, dims):
    """The prior written out: beta * mean over the batch of ||mu[:, :dims]||^2."""
    return beta * mu[..., :dims].pow(2).sum(dim=-1).mean()


def _models(beta: float, dims: int | None = None):
    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.randn(16, 7)}, batch_size=[16])
    prior = ResidualPriorMLPModel(
        obs,
        GROUPS,
        "actor",
        3,
        hidden_dims=[8],
        distribution_cfg=DIST,
        residual_prior=beta,
        residual_prior_dims=dims,
    )
    plain = MLPModel(obs, GROUPS, "actor", 3, hidden_dims=[8], distribution_cfg=DIST)
    plain.load_state_dict(prior.state_dict())
    with torch.no_grad():  # a policy away from the reference, so that the prior pulls
        for m in (prior, plain):
            m.mlp[-1].bias.copy_(torch.tensor([0.3, -0.2, 0.1]))
    return obs, prior, plain


def _grads(model):
    return [p.grad.clone() for p in model.parameters() if p.grad is not None]


@pytest.mark.parametrize("dims", [None, 2])
def test_the_actor_gradient_gains_exactly_the_priors_gradient(dims):
    beta = 2.5
    obs, prior, plain = _models(beta, dims)
    actions = torch.randn(16, 3) * 0.03
    adv = torch.randn(16)

    # PPO's update pass: stochastic forward, a loss of the log-probability
    prior(obs, stochastic_output=True)
    (-(adv * prior.get_output_log_prob(actions)).mean()).backward()

    plain(obs, stochastic_output=True)
    mu = plain.output_distribution_params[0]
    (-(adv * plain.get_output_log_prob(actions)).mean() + residual_prior_loss(mu, beta, dims)).backward()

    for a, b in zip(_grads(prior), _grads(plain), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)
    # and the prior is not nothing: without it the gradient differs
    _, none, _ = _models(0.0)
    none(obs, stochastic_output=True)
    (-(adv * none.get_output_log_prob(actions)).mean()).backward()
    assert not torch.allclose(_grads(none)[-2], _grads(prior)[-2])  # the output layer's bias


def test_rollouts_state_and_export_are_rsl_rls_own():
    obs, prior, plain = _models(10.0)
    with torch.inference_mode():
        torch.testing.assert_close(prior(obs), plain(obs))
    assert prior.state_dict().keys() == plain.state_dict().keys()
    jit = torch.jit.script(copy.deepcopy(prior).as_jit())
    torch.testing.assert_close(jit(obs["policy"]), plain(obs).detach())
