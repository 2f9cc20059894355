"""The Wasserstein critic: gradient penalty and its first-layer fast path, loss direction, the
input forms and reward transforms of LWAIL's and WDAIL's critics, pseudo-reward."""

import pytest
import torch
from torch import nn

from lwail.rl.critic import (
    Critic,
    RewardTransform,
    critic_loss,
    gradient_penalty,
    gradient_penalty_after_first_layer,
    pseudo_reward,
)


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
    critic = Critic(state_dim=8, input_form=input_form)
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
    critic = Critic(state_dim=4)
    phi_s, phi_next = torch.randn(256, 4) * 10, torch.randn(256, 4) * 10
    reward = pseudo_reward(critic, phi_s, phi_next)
    assert reward.shape == (256,)
    assert torch.all((reward > 0) & (reward < 1))
    f = critic(critic.pair_input(phi_s, phi_next))
    order = torch.argsort(f)
    assert torch.all(torch.diff(reward[order]) <= 0)


def test_input_forms():
    critic = Critic(state_dim=2, input_form="difference")
    x = critic.pair_input(torch.tensor([[1.0, 2.0]]), torch.tensor([[4.0, 6.0]]))
    assert x.tolist() == [[1.0, 2.0, 3.0, 4.0]]
    concat = Critic(state_dim=2, input_form="concat")
    x = concat.pair_input(torch.tensor([[1.0, 2.0]]), torch.tensor([[4.0, 6.0]]))
    assert x.tolist() == [[1.0, 2.0, 4.0, 6.0]]


def test_training_pushes_f_down_on_expert_and_reward_up():
    torch.manual_seed(0)
    critic = Critic(state_dim=2)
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


@pytest.mark.parametrize(
    ("activation", "first_bias"),
    [(nn.ReLU, 0.0), (nn.Tanh, 0.0), (nn.ReLU, -100.0)],  # the last: every unit off, zero grad
)
def test_the_first_layer_penalty_is_the_plain_one_in_value_and_gradients(activation, first_bias):
    torch.manual_seed(0)
    critic = Critic(state_dim=6, hidden=(16, 16), activation=activation).double()
    with torch.no_grad():
        critic.net[0].weight.mul_(4.0)  # far from unit norm: large penalty gradients
        critic.net[0].bias.fill_(first_bias)
    x_expert, x_agent = torch.randn(64, 12).double() + 1.0, torch.randn(64, 12).double()
    parameters = list(critic.parameters())

    plain = gradient_penalty(critic, x_expert, x_agent, 10.0, torch.Generator().manual_seed(3))
    first = critic.net[0]
    fast = gradient_penalty_after_first_layer(
        critic.net, first(x_expert), first(x_agent), 10.0, torch.Generator().manual_seed(3)
    )

    assert plain > 1.0
    torch.testing.assert_close(fast, plain, rtol=1e-12, atol=1e-12)
    plain_grads = torch.autograd.grad(plain, parameters, allow_unused=True)
    fast_grads = torch.autograd.grad(fast, parameters, allow_unused=True)
    for fast_grad, plain_grad in zip(fast_grads, plain_grads, strict=True):
        if plain_grad is None:  # the last layer's bias never reaches grad_x f
            assert fast_grad is None
        else:
            torch.testing.assert_close(fast_grad, plain_grad, rtol=1e-10, atol=1e-12)


def test_the_first_layer_penalty_refuses_a_net_whose_first_module_is_not_linear():
    net = nn.Sequential(nn.LayerNorm(4), nn.Linear(4, 8), nn.ReLU(), nn.Linear(8, 1))
    h = torch.randn(16, 4)
    with pytest.raises(TypeError, match=r"first module is an nn\.Linear, not LayerNorm"):
        gradient_penalty_after_first_layer(net, h, h, 10.0)
    critic = Critic(state_dim=2)
    critic.net = net
    x_expert, x_agent = torch.randn(16, 4), torch.randn(16, 4)
    with pytest.raises(TypeError, match="take `gradient_penalty` on its inputs"):
        critic_loss(critic, x_expert, x_agent, 10.0)
    loss, _ = critic_loss(critic, x_expert, x_agent, 10.0, penalty="plain")  # the definition
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="penalty must be 'first-layer' or 'plain'"):
        critic_loss(critic, x_expert, x_agent, 10.0, penalty="input")


@pytest.mark.parametrize("penalty", ["first-layer", "plain"])
def test_the_expert_side_sets_the_sign_of_the_loss_and_of_the_reward(penalty):
    """One critic, read LWAIL's way (f low on the expert) and WDAIL's (D high): the same W and
    penalty, opposite losses, and rewards that are higher for the expert either way."""
    torch.manual_seed(0)
    lwail = Critic(state_dim=3)
    wdail = Critic(state_dim=3, reward_transform=RewardTransform("high", "exp"), symbol="d")
    wdail.load_state_dict(lwail.state_dict())
    x_expert, x_agent = torch.randn(64, 6) + 1.0, torch.randn(64, 6)

    low, low_stats = critic_loss(
        lwail, x_expert, x_agent, 10.0, torch.Generator().manual_seed(1), penalty=penalty
    )
    high, high_stats = critic_loss(
        wdail, x_expert, x_agent, 10.0, torch.Generator().manual_seed(1), penalty=penalty
    )

    wasserstein = low_stats["critic/wasserstein"]
    penalty_term = low_stats["critic/gradient_penalty"]
    assert wasserstein.abs() > 1e-3
    assert torch.equal(high_stats["critic/wasserstein"], wasserstein)
    assert torch.equal(high_stats["critic/gradient_penalty"], penalty_term)
    assert torch.equal(low, wasserstein + penalty_term)
    assert torch.equal(high, -wasserstein + penalty_term)
    assert torch.equal(high_stats["critic/d_expert"], low_stats["critic/f_expert"])
    f = lwail(x_agent)
    torch.testing.assert_close(lwail.reward_transform(f), torch.sigmoid(-f))
    torch.testing.assert_close(wdail.reward_transform(f), torch.exp(f))
    assert torch.equal(lwail.reward_transform.expert_score(f), -f)


def test_a_state_action_critic_sees_the_state_and_the_action():
    critic = Critic(state_dim=3, hidden=(8,), input_form="state-action", action_dim=2)
    assert critic.net[0].in_features == 5
    x = critic.pair_input(torch.tensor([[1.0, 2.0, 3.0]]), torch.tensor([[4.0, 5.0]]))
    assert x.tolist() == [[1.0, 2.0, 3.0, 4.0, 5.0]]
    assert critic(x).shape == (1,)
    with pytest.raises(ValueError, match="'state-action' critic needs action_dim"):
        Critic(state_dim=3, input_form="state-action")
    with pytest.raises(ValueError, match="input_form must be one of 'concat', 'difference'"):
        Critic(state_dim=3, input_form="sum")


def test_a_reward_transform_refuses_unknown_settings():
    with pytest.raises(ValueError, match="expert_side must be 'low' or 'high'"):
        RewardTransform("up", "exp")
    with pytest.raises(ValueError, match="form must be one of exp, sigmoid"):
        RewardTransform("high", "tanh")
