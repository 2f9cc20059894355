"""The Wasserstein critic: gradient penalty, loss direction, pseudo-reward."""

import pytest
import torch
from torch import nn

from lwail.rl.critic import Critic, critic_loss, gradient_penalty, pseudo_reward


def test_gradient_penalty_of_a_linear_critic_is_hand_computable():
    # f(x) = w.x + b has gradient w everywhere, so GP = coef * (||w|| - 1)^2 exactly.
    critic = nn.Linear(3, 1)
    with torch.no_grad():
        critic.weight.copy_(torch.tensor([[3.0, 0.0, 4.0]]))  # ||w|| = 5
    x_expert, x_agent = torch.randn(64, 3), torch.randn(64, 3)
    penalty = gradient_penalty(critic, x_expert, x_agent, coef=10.0)
    assert torch.isclose(penalty, torch.tensor(10.0 * (5.0 - 1.0) ** 2))


def test_gradient_penalty_vanishes_for_a_unit_norm_linear_critic():
    critic = nn.Linear(2, 1)
    with torch.no_grad():
        critic.weight.copy_(torch.tensor([[0.6, 0.8]]))
    penalty = gradient_penalty(critic, torch.randn(32, 2), torch.randn(32, 2), coef=10.0)
    assert penalty.abs() < 1e-10


def test_gradient_penalty_is_differentiable_in_the_critic_parameters():
    critic = nn.Sequential(nn.Linear(4, 8), nn.Tanh(), nn.Linear(8, 1))
    penalty = gradient_penalty(critic, torch.randn(16, 4), torch.randn(16, 4), coef=10.0)
    penalty.backward()
    assert critic[0].weight.grad is not None and critic[0].weight.grad.abs().sum() > 0


@pytest.mark.parametrize("input_form", ["concat", "difference"])
def test_critic_loss_equals_the_plain_penalty_on_the_inputs(input_form):
    torch.manual_seed(0)
    critic = Critic(embed_dim=8, input_form=input_form)
    x_expert = critic.pair_input(torch.randn(128, 8) + 1.0, torch.randn(128, 8))
    x_agent = critic.pair_input(torch.randn(128, 8), torch.randn(128, 8) - 1.0)

    loss, stats = critic_loss(critic, x_expert, x_agent, 10.0, torch.Generator().manual_seed(3))
    fast = torch.autograd.grad(loss, list(critic.parameters()))
    # the straightforward loss: the penalty's gradient taken on the interpolated inputs
    wasserstein = torch.tanh(critic(x_expert)).mean() - torch.tanh(critic(x_agent)).mean()
    penalty = gradient_penalty(critic, x_expert, x_agent, 10.0, torch.Generator().manual_seed(3))
    plain = torch.autograd.grad(wasserstein + penalty, list(critic.parameters()))

    assert penalty > 1.0  # far from unit norm, so the penalty's gradients are large
    torch.testing.assert_close(stats["critic/gradient_penalty"], penalty.detach())
    torch.testing.assert_close(loss, wasserstein + penalty)
    for fast_grad, plain_grad in zip(fast, plain, strict=True):
        torch.testing.assert_close(fast_grad, plain_grad, rtol=1e-4, atol=1e-6)


def test_pseudo_reward_is_in_unit_interval_and_falls_as_f_rises():
    torch.manual_seed(0)
    critic = Critic(embed_dim=4)
    phi_s, phi_next = torch.randn(256, 4) * 10, torch.randn(256, 4) * 10
    reward = pseudo_reward(critic, phi_s, phi_next)
    assert reward.shape == (256,)
    assert torch.all((reward > 0) & (reward < 1))
    f = critic(critic.pair_input(phi_s, phi_next))
    order = torch.argsort(f)
    assert torch.all(torch.diff(reward[order]) <= 0)


def test_input_forms():
    critic = Critic(embed_dim=2, input_form="difference")
    x = critic.pair_input(torch.tensor([[1.0, 2.0]]), torch.tensor([[4.0, 6.0]]))
    assert x.tolist() == [[1.0, 2.0, 3.0, 4.0]]
    concat = Critic(embed_dim=2, input_form="concat")
    x = concat.pair_input(torch.tensor([[1.0, 2.0]]), torch.tensor([[4.0, 6.0]]))
    assert x.tolist() == [[1.0, 2.0, 4.0, 6.0]]


def test_training_pushes_f_down_on_expert_and_reward_up():
    torch.manual_seed(0)
    critic = Critic(embed_dim=2)
    optimizer = torch.optim.Adam(critic.parameters(), lr=1e-3)
    expert = torch.randn(512, 4) + 2.0
    agent = torch.randn(512, 4) - 2.0
    for _ in range(200):
        loss, _ = critic_loss(critic, expert, agent, gp_coef=10.0)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert critic(expert).mean() < critic(agent).mean()
    r_expert = pseudo_reward(critic, expert[:, :2], expert[:, 2:]).mean()
    r_agent = pseudo_reward(critic, agent[:, :2], agent[:, 2:]).mean()
    assert r_expert > r_agent + 0.2
