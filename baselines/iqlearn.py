"""IQ-Learn (Garg et al. 2021, "Inverse soft-Q Learning for Imitation") on a SAC actor, and
IQ-Learn whose Q sees frozen ICVF embeddings (Table 8).

As the release (Div99/IQ-Learn, `iq_learn/`, run with `scripts/run_mujoco.sh`) runs it:
- Q(s, a): one MLP 256-256 ReLU (SingleQCritic, orthogonal init), a target copy updated softly
  (tau 0.005) every step, Adam lr 3e-4; V(s) = Q(s, a') - alpha log pi(a'|s), a' ~ pi(.|s);
  the target's V at s' (no gradient) in y = gamma (1 - done) V'(s'), time-limit ends not done;
- the critic loss (`iq_loss`): -E_E[Q - y] + the value term + the chi^2 regularizer
  1/(4 * 0.5) E[(Q - y)^2] over expert pairs and the agent's states with a' ~ pi (the
  release's method.regularize=True); the value term 'v0' (1 - gamma) E_E[V(s)] (the release
  averages V over the batch's expert states) for Hopper and Walker2d, 'value'
  E_{E+pi}[V(s) - y] for HalfCheetah and Ant (run_mujoco.sh);
- the actor: a tanh-squashed Gaussian, MLP 256-256 ReLU, log std in [-5, 2], Adam lr 3e-5,
  loss E[alpha log pi(a|s) - Q(s, a)] over the agent's and the expert's states; fixed
  temperature alpha 1e-2 (Ant 1e-3);
- batches of 256 agent and 256 expert transitions; one update per env step once more than
  1280 transitions are stored; actions always from the policy (no random warm-up).

State-only (`expert_actions=False`): the expert's actions are replaced by the current policy's
actions at the expert states (Garg et al. 2021; the release's only_expert_states pairs expert states
with the agent batch's actions instead). Small liberties: one action sample a' per state
serves V, the regularizer's Q(s, a') and the v0 term (the release draws three; the same
expectations); expert transitions carry done = 0 (the demonstrations keep no terminal flags);
expert batches are drawn without replacement, tiled when the expert set is smaller than a batch
(subsampled demonstrations, Table 6).
The run is the project's off-policy loop (`lwail.training.loop`) with IQ-Learn as its learner
(`IQLearnLearner`) and an expert batch drawn beside the agent's (`ExpertAndAgentReplay`): the
env stepping, buffer, evaluation, run logging, progress line, NaN checks and checkpoints
(`lwail.checkpoint`: a rerun of an interrupted run resumes from its last evaluation) are TD3's.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.common import draw_indices
from lwail.bounds import BUDGET, DISCOUNT, FINITE, POSITIVE, FieldBounds, ScaleBudgets
from lwail.config import EncoderConfig, RunConfig, to_dict, with_overrides
from lwail.data.demonstrations import Demonstrations, demonstrations_for
from lwail.errors import UserError
from lwail.methods import Method
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.embedding import Identity, embed
from lwail.rl.nets import mlp
from lwail.rl.rewards import EnvReward
from lwail.rl.td3 import Batch
from lwail.runs import Run
from lwail.tasks import Task, get_task
from lwail.training.encoders import encoder_for
from lwail.training.learner import max_action
from lwail.training.loop import Schedule, Stats, train_single

ValueLoss = Literal["v0", "value"]
RELEASE_VALUES: dict[str, dict[str, object]] = {
    "Hopper-v5": {"value_loss": "v0", "temperature": 1e-2},
    "Walker2d-v5": {"value_loss": "v0", "temperature": 1e-2},
    "HalfCheetah-v5": {"value_loss": "value", "temperature": 1e-2},
    "Ant-v5": {"value_loss": "value", "temperature": 1e-3},
}
"""run_mujoco.sh's per-task settings (method.loss, agent.init_temp); by env, so the
mismatched HalfCheetah takes HalfCheetah's."""
DEFAULT_VALUES: dict[str, object] = {"value_loss": "value", "temperature": 1e-2}
"""Tasks run_mujoco.sh does not cover (maze2d): conf/method/iq.yaml's loss, sac.yaml's temp."""


@dataclass(frozen=True)
class IQLearnConfig(RunConfig):
    """IQ-Learn (the release's SAC agent and run_mujoco.sh settings). None: the release's value
    for the task, resolved when the run starts and saved with it."""

    hidden: tuple[int, ...] = (256, 256)
    """Q and actor hidden sizes (sac.yaml: hidden_dim 256, hidden_depth 2)."""
    batch_size: int = 256
    """Agent transitions per update, and as many expert ones (train.batch)."""
    critic_lr: float = 3e-4
    actor_lr: float = 3e-5
    """run_mujoco.sh's agent.actor_lr (sac.yaml's default is 3e-4)."""
    temperature: float | None = None
    """Fixed SAC temperature alpha (agent.init_temp, learn_temp false): 1e-2, Ant 1e-3."""
    gamma: float = 0.99
    tau: float = 0.005
    """Soft target update rate, every step (critic_tau)."""
    chi2_alpha: float = 0.5
    """The chi^2 regularizer is 1/(4 chi2_alpha) E[(Q - y)^2] (method.alpha)."""
    value_loss: ValueLoss | None = None
    """'v0' (Hopper, Walker2d) or 'value' (HalfCheetah, Ant): run_mujoco.sh's method.loss."""
    learning_starts: int = 1280
    """Updates begin once more transitions than this are stored (env.initial_mem)."""
    buffer_size: int = 500_000
    """Agent replay capacity (the release: env.replay_mem 1e6 // 2)."""
    expert_actions: bool = True
    """False: state-only, the policy's actions at the expert states (only_expert_states)."""
    log_std_bounds: tuple[float, float] = (-5.0, 2.0)

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {"batch_size": 16, "learning_starts": 500},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(
            (
                "hidden", "batch_size", "critic_lr", "actor_lr", "temperature", "chi2_alpha",
                "learning_starts",
            ),
            POSITIVE,
        ),
        **dict.fromkeys(("gamma", "tau"), DISCOUNT),
        "buffer_size": BUDGET,
        "log_std_bounds": FINITE,
    }  # fmt: skip


@dataclass(frozen=True)
class IQLearnICVFConfig(IQLearnConfig, EncoderConfig):
    """IQ-Learn whose Q sees frozen ICVF embeddings phi(s) (Table 8); the actor sees raw states;
    the encoder as LWAIL's."""


def iq_loss(
    q_expert: Tensor,
    q_policy: Tensor,
    v_expert: Tensor,
    v_agent: Tensor,
    y_expert: Tensor,
    y_agent: Tensor,
    *,
    gamma: float,
    chi2_alpha: float,
    value_loss: str,
) -> tuple[Tensor, dict[str, float]]:
    """IQ-Learn's critic loss with the chi^2 regularizer, all inputs (B,):

    q_expert Q(s_E, a_E); q_policy Q(s, a'), a' ~ pi, at the agent's states; v_expert, v_agent
    V(s) at the expert's and the agent's states; y_expert, y_agent gamma (1 - done) V'(s').
    loss = -mean(q_expert - y_expert) + value + 1/(4 chi2_alpha) mean([q_expert - y_expert,
    q_policy - y_agent]^2), value = (1 - gamma) mean(v_expert) ('v0') or mean([v_expert -
    y_expert, v_agent - y_agent]) ('value').
    """
    reward_expert = q_expert - y_expert
    softq = -reward_expert.mean()
    if value_loss == "v0":
        value = (1.0 - gamma) * v_expert.mean()
    elif value_loss == "value":
        value = torch.cat([v_expert - y_expert, v_agent - y_agent]).mean()
    else:
        raise ValueError(f"value_loss must be 'v0' or 'value', not {value_loss!r}")
    regularized = torch.cat([reward_expert, q_policy - y_agent])
    chi2 = regularized.pow(2).mean() / (4.0 * chi2_alpha)
    loss = softq + value + chi2
    return loss, {
        "iq/loss": loss.item(),
        "iq/softq_loss": softq.item(),
        "iq/value_loss": value.item(),
        "iq/chi2_loss": chi2.item(),
        "iq/v_expert": v_expert.mean().item(),
        "iq/reward_expert": reward_expert.mean().item(),
        "iq/reward_agent": (q_policy - y_agent).mean().item(),
    }


def orthogonal_init(module: nn.Module) -> None:
    """The release's orthogonal_init_: orthogonal weights, zero biases, every Linear."""
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight)
        nn.init.zeros_(module.bias)


class SquashedGaussianActor(nn.Module):
    """pi(a|s): a = max_action * tanh(u), u ~ N(mu(s), std(s)), log std squashed into
    `log_std_bounds` (the release's DiagGaussianActor). (B, obs) -> (B, act)."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        max_action: float,
        log_std_bounds: tuple[float, float],
    ) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden, 2 * act_dim)
        self.max_action, self.log_std_bounds = max_action, log_std_bounds
        self.apply(orthogonal_init)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """(B, obs) -> mean and log std of u, (B, act) each."""
        mu, log_std = self.net(obs).chunk(2, dim=-1)
        low, high = self.log_std_bounds
        return mu, low + 0.5 * (high - low) * (torch.tanh(log_std) + 1.0)

    def sample(self, obs: Tensor, generator: torch.Generator | None) -> tuple[Tensor, Tensor]:
        """A reparameterized action (B, act) and its log-probability (B,)."""
        mu, log_std = self(obs)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device)
        u = mu + log_std.exp() * noise
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        # log |d tanh(u)/du| = 2 (log 2 - u - softplus(-2u)), stable for large |u|
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
        log_prob = log_prob - mu.shape[-1] * math.log(self.max_action)
        return self.max_action * torch.tanh(u), log_prob

    def deterministic(self, obs: Tensor) -> Tensor:
        """The mode's image max_action * tanh(mu(s)) (the release evaluates dist.mean)."""
        return self.max_action * torch.tanh(self(obs)[0])


class QNetwork(nn.Module):
    """Q(phi(s), a) over frozen features. (B, k), (B, act) -> (B,)."""

    def __init__(self, feature_dim: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = mlp(feature_dim + act_dim, hidden, 1)
        self.apply(orthogonal_init)

    def forward(self, features: Tensor, actions: Tensor) -> Tensor:
        return self.net(torch.cat([features, actions], dim=-1)).squeeze(-1)


STATE_MODULES = ("actor", "q", "q_target", "actor_optimizer", "q_optimizer")
"""What IQLearn's `state_dict` holds besides its generator."""


class IQLearn:
    """Q, its target, the actor, their optimizers. `update` takes an agent and an expert batch
    and never touches a buffer or an env."""

    def __init__(
        self,
        *,
        obs_dim: int,
        act_dim: int,
        max_action: float,
        encoder: nn.Module,
        config: IQLearnConfig,
        device: torch.device | str,
        generator: torch.Generator,
    ) -> None:
        assert config.temperature is not None and config.value_loss is not None
        self.config, self.encoder, self.generator = config, encoder, generator
        self.temperature, self.value_loss = config.temperature, config.value_loss
        self.actor = SquashedGaussianActor(
            obs_dim, act_dim, config.hidden, max_action, config.log_std_bounds
        ).to(device)
        self.q = QNetwork(encoder.dim, act_dim, config.hidden).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.q_optimizer = torch.optim.Adam(self.q.parameters(), lr=config.critic_lr)

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimizers and the generator's state (the encoder is frozen)."""
        return {
            **{name: getattr(self, name).state_dict() for name in STATE_MODULES},
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in STATE_MODULES:
            getattr(self, name).load_state_dict(state[name])
        self.generator.set_state(state["generator"])

    def act(self, obs: Tensor) -> Tensor:
        """An exploratory action for (obs,) or (B, obs) observations."""
        with torch.no_grad():
            return self.actor.sample(obs.reshape(-1, obs.shape[-1]), self.generator)[0]

    def update(self, agent: Batch, expert: Batch) -> dict[str, float]:
        """One critic step on IQ-Learn's loss, one actor step, the target's soft update."""
        c, alpha = self.config, self.temperature
        n = expert.obs.shape[0]
        expert_actions = expert.actions
        if not c.expert_actions:
            expert_actions = self.act(expert.obs)
        obs = torch.cat([expert.obs, agent.obs])
        next_obs = torch.cat([expert.next_obs, agent.next_obs])
        done = torch.cat([expert.terminated, agent.terminated])
        phi, phi_next = embed(self.encoder, obs), embed(self.encoder, next_obs)
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.sample(next_obs, self.generator)
            next_v = self.q_target(phi_next, next_actions) - alpha * next_log_prob
            y = c.gamma * (1.0 - done) * next_v
            actions_pi, log_prob_pi = self.actor.sample(obs, self.generator)
        q_data = self.q(phi, torch.cat([expert_actions, agent.actions]))
        q_pi = self.q(phi, actions_pi)
        v = q_pi - alpha * log_prob_pi
        loss, info = iq_loss(
            q_data[:n],
            q_pi[n:],
            v[:n],
            v[n:],
            y[:n],
            y[n:],
            gamma=c.gamma,
            chi2_alpha=c.chi2_alpha,
            value_loss=self.value_loss,
        )
        self.q_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.q_optimizer.step()

        actions, log_prob = self.actor.sample(obs, self.generator)
        actor_loss = (alpha * log_prob - self.q(phi, actions)).mean()
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(list(self.q_target.parameters()), list(self.q.parameters()), c.tau)
        return {**info, "actor/loss": actor_loss.item(), "actor/entropy": -log_prob.mean().item()}


def resolve(config: IQLearnConfig, task: Task) -> IQLearnConfig:
    """Fill the fields left None with the release's values for the task."""
    values = RELEASE_VALUES.get(task.env_id, DEFAULT_VALUES)
    return with_overrides(config, {k: v for k, v in values.items() if getattr(config, k) is None})


def check_config(config: IQLearnConfig) -> None:
    for name in ("batch_size", "buffer_size"):
        value = getattr(config, name)
        if not isinstance(value, int) or value <= 0:
            raise UserError(f"{name} must be a positive integer, got {value!r}")
    if config.learning_starts < 0:
        raise UserError(f"learning_starts must be >= 0, got {config.learning_starts}")
    assert config.temperature is not None
    if config.temperature <= 0 or config.chi2_alpha <= 0:
        raise UserError("temperature and chi2_alpha must be positive")
    if config.value_loss not in ("v0", "value"):
        raise UserError(f"value_loss must be 'v0' or 'value', not {config.value_loss!r}")


class IQLearnLearner:
    """One IQ-Learn as the off-policy loop's `Learner`: it explores with samples of pi (no
    random warm-up, as the release) and is evaluated on pi's mode; it updates on an agent and
    an expert batch (`ExpertAndAgentReplay`)."""

    name = "IQ-Learn"

    def __init__(self, agent: IQLearn) -> None:
        self.agent, self.generators = agent, [agent.generator]

    def act(self, k: int, obs: Tensor) -> Tensor:
        with torch.no_grad():
            return self.agent.actor.deterministic(obs)

    def explore(self, obs: Tensor, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        return self.agent.act(obs).cpu().numpy()

    def update(self, batch: tuple[Batch, Batch]) -> Sequence[Stats]:
        agent, expert = batch
        return [self.agent.update(agent, expert)]


class ExpertAndAgentReplay:
    """IQ-Learn's batches: `batch_size` expert transitions (drawn without replacement, tiled
    when the expert set is smaller; done = 0, the demonstrations keep no terminal flags), then
    as many of the agent's, uniformly from its replay."""

    def __init__(self, buffer: ReplayBuffer, demos: Demonstrations) -> None:
        self.buffer, self.expert_count = buffer, demos.num_pairs
        self.expert_obs, self.expert_actions, self.expert_next_obs = (
            torch.as_tensor(x, dtype=torch.float32, device=buffer.device)
            for x in (demos.observations, demos.actions, demos.next_observations)
        )

    def draw(
        self, batch_size: int, generators: Sequence[torch.Generator]
    ) -> tuple[tuple[Batch, Batch], list[Stats]]:
        """((agent, expert), no stats: IQ-Learn trains on no reward)."""
        i = draw_indices(self.expert_count, batch_size, generators[0])
        done = torch.zeros(batch_size, device=self.buffer.device)
        expert = Batch(
            self.expert_obs[i], self.expert_actions[i], done, self.expert_next_obs[i], done
        )
        return (self.buffer.sample(batch_size, generators[0]), expert), [{}]


def iqlearn_schedule(config: IQLearnConfig) -> Schedule:
    """No random warm-up; updates once more transitions than `learning_starts` are stored."""
    return Schedule(
        start_steps=0,
        learning_starts=config.learning_starts + 1,
        buffer_size=config.buffer_size,
        batch_size=config.batch_size,
    )


def run_iqlearn(config: IQLearnConfig, run: Run, progress: bool, encoder: nn.Module) -> None:
    """IQ-Learn on the off-policy loop, its Q on `encoder`'s features."""
    task = get_task(config.task)
    config = resolve(config, task)
    check_config(config)
    run.record_config(to_dict(config))
    demos = demonstrations_for(config, task)
    device = torch.device(config.device)
    agent = IQLearn(
        obs_dim=task.obs_dim,
        act_dim=task.act_dim,
        max_action=max_action(task),
        encoder=encoder,
        config=config,
        device=device,
        generator=torch.Generator(device=device).manual_seed(config.seed),
    )
    train_single(
        config,
        iqlearn_schedule(config),
        IQLearnLearner(agent),
        lambda buffers, _: ExpertAndAgentReplay(buffers.buffers[0], demos),
        EnvReward(),
        run,
        checkpoints=agent,
        progress=progress,
    )


def train_iqlearn(config: IQLearnConfig, run: Run, progress: bool = True) -> None:
    run_iqlearn(config, run, progress, Identity(get_task(config.task).obs_dim).to(config.device))


def train_iqlearn_icvf(config: IQLearnICVFConfig, run: Run, progress: bool = True) -> None:
    run_iqlearn(config, run, progress, encoder_for(config, get_task(config.task)))


METHODS = (
    Method(
        "iqlearn",
        IQLearnConfig,
        train_iqlearn,
        "IQ-Learn: inverse soft-Q with the chi^2 regularizer, SAC actor (B.4)",
    ),
    Method(
        "iqlearn-icvf",
        IQLearnICVFConfig,
        train_iqlearn_icvf,
        "IQ-Learn whose Q sees frozen ICVF embeddings (Table 8)",
    ),
)
