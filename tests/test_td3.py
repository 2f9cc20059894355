"""TD3: its target, its policy delay, the fused, compiled and hand-written gradient paths, and
stacked seeds."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch import nn

from lwail.fast.backprop import HAND_GRADIENTS
from lwail.fast.stacked import StackedTD3
from lwail.rl.td3 import TD3, Batch, CompileMode, TD3Config


def batch(seed: int, n: int = 64) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(
        obs=torch.randn(n, 5, generator=g),
        actions=torch.rand(n, 2, generator=g) * 2 - 1,
        rewards=torch.randn(n, generator=g),
        next_obs=torch.randn(n, 5, generator=g),
        terminated=(torch.rand(n, generator=g) < 0.2).float(),
    )


def agent(
    fused: bool = True,
    compile_mode: CompileMode | None = None,
    seed: int = 0,
    hand_gradients: bool = True,
) -> TD3:
    """A small TD3 whose networks and generator are seeded by `seed`."""
    torch.manual_seed(seed)
    config = TD3Config(hidden=(32, 32), batch_size=64)
    return TD3(
        obs_dim=5,
        act_dim=2,
        max_action=2.0,
        config=config,
        generator=torch.Generator().manual_seed(seed),
        fused=fused,
        compile_mode=compile_mode,
        hand_gradients=HAND_GRADIENTS if hand_gradients else None,
    )


def test_target_does_not_bootstrap_past_terminals_and_clips_the_noisy_action():
    td3 = agent(fused=False)
    td3.config = dataclasses.replace(td3.config, policy_noise=1e6, noise_clip=1e6)
    b = batch(0)
    noise = torch.randn(b.actions.shape)
    target = td3.target(b, noise)
    done = b.terminated == 1
    torch.testing.assert_close(target[done], b.rewards[done])
    # with huge noise the clipped action sits on the bound: Q'(s', +-2) for every dimension
    assert torch.all(target[~done] != b.rewards[~done])


def test_losses_are_td3s_written_with_the_modules():
    td3, b = agent(), batch(0)
    for step in range(4):  # targets and online networks apart
        td3.update(batch(10 + step))
    noise = torch.randn(b.actions.shape)
    bound, c = 2.0, td3.config
    with torch.no_grad():
        smoothing = (noise * c.policy_noise * bound).clamp(
            -c.noise_clip * bound, c.noise_clip * bound
        )
        next_action = (td3.actor_target(b.next_obs) + smoothing).clamp(-bound, bound)
        x_next = torch.cat([b.next_obs, next_action], -1)
        next_q = torch.min(td3.critic_target.q1(x_next), td3.critic_target.q2(x_next)).squeeze(-1)
        y = b.rewards + c.gamma * (1 - b.terminated) * next_q
        x = torch.cat([b.obs, b.actions], -1)
        q1, q2 = td3.critic.q1(x).squeeze(-1), td3.critic.q2(x).squeeze(-1)
        expected_critic = ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()
        expected_actor = -td3.critic.q1(torch.cat([b.obs, td3.actor(b.obs)], -1)).mean()
    loss, q_mean = td3.critic_loss(b, noise)
    torch.testing.assert_close(loss, expected_critic)
    torch.testing.assert_close(q_mean, q1.mean())
    torch.testing.assert_close(td3.actor_loss(b.obs), expected_actor)


def test_actor_and_targets_move_only_every_policy_delay_updates():
    td3 = agent(fused=False)
    actor_before = [p.clone() for p in td3.actor.parameters()]
    info = td3.update(batch(1))
    assert "td3/actor_loss" not in info
    assert all(torch.equal(a, b) for a, b in zip(actor_before, td3.actor.parameters(), strict=True))
    info = td3.update(batch(2))
    assert "td3/actor_loss" in info
    assert any(
        not torch.equal(a, b) for a, b in zip(actor_before, td3.actor.parameters(), strict=True)
    )


def assert_same_networks(a: TD3, b: TD3) -> None:
    for net_a, net_b in (
        (a.critic, b.critic),
        (a.actor, b.actor),
        (a.critic_target, b.critic_target),
        (a.actor_target, b.actor_target),
    ):
        for p, q in zip(net_a.parameters(), net_b.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_fused_adam_matches_the_per_parameter_loop():
    fused, plain = agent(fused=True), agent(fused=False)
    for step in range(20):
        fused.update(batch(step))
        plain.update(batch(step))
    assert_same_networks(fused, plain)


@pytest.mark.parametrize(
    "fast",
    [
        {"hand_gradients": True},
        {"compile_mode": "default"},
        {"compile_mode": "default", "hand_gradients": False},
        # on CPU without CUDA graphs, but through the copies of the outputs they need
        {"compile_mode": "reduce-overhead"},
    ],
    ids=["hand", "hand-compiled", "autograd-compiled", "hand-graphs"],
)
def test_fast_update_matches_plain_autograd(fast: dict):
    fast_agent, plain = agent(**fast), agent(hand_gradients=False)
    assert (fast_agent.hand_gradients is HAND_GRADIENTS) == fast.get("hand_gradients", True)
    assert not plain.hand_gradients and plain.compile_mode is None
    for step in range(20):  # 10 actor steps
        got, expected = fast_agent.update(batch(step)), plain.update(batch(step))
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            torch.testing.assert_close(got[key], value, rtol=1e-4, atol=1e-5)
    assert_same_networks(fast_agent, plain)
    # the networks did move: the comparison is not between two untouched inits
    assert not torch.allclose(fast_agent.actor(batch(0).obs), agent().actor(batch(0).obs))


def test_hand_written_gradients_are_autograds():
    td3, b = agent(), batch(0)
    noise = torch.randn(b.actions.shape)
    actor_params, critic_params = list(td3.actor.parameters()), list(td3.critic.parameters())

    def gradients(params: list[nn.Parameter]) -> list[torch.Tensor]:
        return [p.grad.clone() for p in params]  # type: ignore[union-attr]

    hand_loss, hand_q = HAND_GRADIENTS.critic(td3, b, noise)
    hand_critic = gradients(critic_params)
    hand_actor_loss = HAND_GRADIENTS.actor(td3, b.obs)
    hand_actor = gradients(actor_params)
    for p in [*actor_params, *critic_params]:
        p.grad = None
    loss, q = td3.critic_loss(b, noise)
    loss.backward()
    plain_critic = gradients(critic_params)
    actor_loss = td3.actor_loss(b.obs)
    actor_loss.backward(inputs=actor_params)
    for got, expected in [
        (hand_loss, loss.detach()),
        (hand_q, q),
        (hand_actor_loss, actor_loss.detach()),
        *zip(hand_critic, plain_critic, strict=True),
        *zip(hand_actor, gradients(actor_params), strict=True),
    ]:
        torch.testing.assert_close(got, expected)


@pytest.mark.parametrize(
    ("compile_mode", "hand_gradients"),
    [(None, True), (None, False), ("default", True), ("default", False)],
)
def test_stacked_seeds_update_as_their_separate_agents_do(
    compile_mode: CompileMode | None, hand_gradients: bool
):
    seeds = (0, 1, 2)
    alone = [agent(seed=s, hand_gradients=False) for s in seeds]
    to_stack = [
        agent(compile_mode=compile_mode, seed=s, hand_gradients=hand_gradients) for s in seeds
    ]
    stacked = StackedTD3(to_stack, [a.generator for a in to_stack])
    for step in range(20):  # seed k gets its own batches; 20 updates = 10 actor steps
        batches = [batch(100 * k + step) for k in range(len(seeds))]
        infos = stacked.update(Batch.stack(batches))
        for k, agent_k in enumerate(alone):
            expected = agent_k.update(batches[k])
            assert infos[k].keys() == expected.keys()
            for key, value in expected.items():
                torch.testing.assert_close(infos[k][key], value, rtol=1e-4, atol=1e-4)
    obs = torch.randn(7, 5)
    for k, agent_k in enumerate(alone):
        torch.testing.assert_close(stacked.act(k, obs), agent_k.act(obs), rtol=1e-4, atol=1e-5)
        for a, b in zip(stacked.actor_of(k).parameters(), agent_k.actor.parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    # The loop's acting: row k of one (K, obs) call is seed k's action for its own obs.
    each = stacked.act_each(obs[: len(seeds)])
    for k, agent_k in enumerate(alone):
        torch.testing.assert_close(each[k], agent_k.act(obs[k]), rtol=1e-4, atol=1e-5)
    # The seeds stayed apart: different inits and batches, different policies.
    assert not torch.allclose(stacked.act(0, obs), stacked.act(1, obs))
