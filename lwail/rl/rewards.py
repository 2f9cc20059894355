"""Where a TD3 learner's reward comes from: the env's, its sigmoid, or LWAIL's critic.

The off-policy loop (`lwail.algorithm.train_reference`, `lwail.training.loop`) is the same for all
three; only this object differs. A
reward source scores sampled batches, runs its own update schedule after each env step, and
reports the per-step pseudo-reward at evaluation (Figures 8 and 9).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch
from torch import Tensor, nn

from lwail.io import write_with
from lwail.rl.buffer import ReplayBuffer
from lwail.rl.contrastive import CURLEncoder
from lwail.rl.critic import Critic, CriticConfig, critic_loss, pseudo_reward
from lwail.rl.embedding import embed
from lwail.rl.td3 import Batch

if TYPE_CHECKING:
    from lwail.envs.maze2d import Layout

TRUE_REWARD = "true_reward"
"""The info key where an env wrapper that replaces the reward keeps the env's own."""


class RewardSource(Protocol):
    learned: bool
    """True when the reward is a learned function of (s, s') that changes during training."""

    def batch_rewards(self, batch: Batch) -> Tensor:
        """(B,) rewards for a replay batch, whose `rewards` field holds the env's."""
        ...

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        """(B,) learned rewards of (s, s') pairs (only for `learned` sources)."""
        ...

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        """Run the source's scheduled updates after env step `step`; {} if none ran."""
        ...

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        """A transition (1, obs) -> (1, obs) was stored at buffer position `index` (what a
        source that caches per transition keys on: `lwail.fast.scoring`)."""
        ...

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        """Mean per-step learned reward over evaluation pairs, with and without the sigmoid."""
        ...

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """The source's state for a checkpoint (`lwail.checkpoint`), `buffer` the one it
        sees."""
        ...

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        """Go on from `checkpoint`'s state, `buffer` already restored."""
        ...

    def save(self, out: Path) -> None:
        """At the end of the run, write into its folder what the report reads of the reward
        (LWAIL: the critic); nothing for the env's reward."""
        ...


class EnvReward:
    """TD3 on the true reward (Table 10, first row)."""

    learned = False

    def batch_rewards(self, batch: Batch) -> Tensor:
        return batch.rewards

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        raise TypeError("the env reward is not a function of (s, s')")

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        return {}

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        pass

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        return {}

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        return {}

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        pass

    def save(self, out: Path) -> None:
        pass


class SigmoidEnvReward(EnvReward):
    """TD3 on sigmoid(true reward) (Table 10, second row): the squashing alone, no critic."""

    def batch_rewards(self, batch: Batch) -> Tensor:
        return torch.sigmoid(batch.rewards)


class WassersteinReward:
    """LWAIL's reward: sigmoid(-f(phi(s), phi(s'))) with f trained against the expert's pairs.

    Schedule (docs/algorithm.md, step 2): at `learning_starts` the critic pretrains for
    `pretrain_steps` full-batch steps on the transitions so far (uniform random actions);
    then every `update_every` steps it takes `update_steps` full-batch steps on exactly the
    `update_every` pairs gathered since, against as many expert pairs.

    A replay batch is scored from its states by the current critic: the same numbers as
    relabelling the whole buffer after every critic update, since the reward is a pure function
    of (s, s') between updates. The fast loop scores from cached embeddings instead
    (`lwail.fast.scoring.CachedRewards`).
    """

    learned = True

    def __init__(
        self,
        *,
        encoder: nn.Module,
        config: CriticConfig,
        expert_obs: np.ndarray,
        expert_next_obs: np.ndarray,
        learning_starts: int,
        device: torch.device | str,
        generator: torch.Generator,
        maze: Layout | None = None,
    ) -> None:
        self.encoder = encoder
        self.config = config
        self.maze = maze
        """A maze2d task's layout: `save` then also writes the heat map's values."""
        self.learning_starts = learning_starts
        self.generator = generator
        self.critic = Critic(encoder.dim, config.hidden, config.input_form).to(device)
        self.optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.expert_obs = torch.as_tensor(expert_obs, dtype=torch.float32, device=device)
        self.expert_next_obs = torch.as_tensor(expert_next_obs, dtype=torch.float32, device=device)
        self.updates = 0
        """Critic updates so far: the version of the critic that scores."""
        # An encoder trained during RL (CURL) takes one auxiliary step per env step.
        self.online_encoder = encoder if isinstance(encoder, CURLEncoder) else None
        self.online_stats: list[dict[str, float]] = []

    def observe(self, index: int, obs: Tensor, next_obs: Tensor) -> None:
        pass  # scored from the states themselves: nothing kept per transition

    def _expert_pairs(self, count: int) -> tuple[Tensor, Tensor]:
        """`count` expert pairs: the set tiled to at least `count`, then drawn without
        replacement, so every pair appears about equally often."""
        n = self.expert_obs.shape[0]
        tiled = torch.arange(n, device=self.expert_obs.device).repeat(-(-count // n))
        pick = torch.randperm(len(tiled), generator=self.generator, device=tiled.device)[:count]
        index = tiled[pick]
        return self.expert_obs[index], self.expert_next_obs[index]

    def fit(self, agent_obs: Tensor, agent_next_obs: Tensor, steps: int) -> dict[str, float]:
        """`steps` full-batch Adam steps of the critic on these agent pairs."""
        expert_obs, expert_next = self._expert_pairs(agent_obs.shape[0])
        x_expert = self.critic.pair_input(
            embed(self.encoder, expert_obs), embed(self.encoder, expert_next)
        )
        x_agent = self.critic.pair_input(
            embed(self.encoder, agent_obs), embed(self.encoder, agent_next_obs)
        )
        stats: dict[str, Tensor] = {}
        for _ in range(steps):
            loss, stats = critic_loss(
                self.critic, x_expert, x_agent, self.config.gp_coef, self.generator
            )
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
        self.updates += 1
        # the last step's stats, read once (each read waits for a GPU's queued steps)
        info = {key: value.item() for key, value in stats.items()}
        return {**info, "critic/updates": float(self.updates)}

    def after_step(self, step: int, buffer: ReplayBuffer) -> dict[str, float]:
        c = self.config
        if self.online_encoder is not None and step >= self.learning_starts:
            self.online_stats.append(self._online_step(buffer))
        if step == self.learning_starts:
            return self._with_online_stats(
                self.fit(*buffer.recent(self.learning_starts), c.pretrain_steps)
            )
        if step > self.learning_starts and (step - self.learning_starts) % c.update_every == 0:
            return self._with_online_stats(self.fit(*buffer.recent(c.update_every), c.update_steps))
        return {}

    def _online_step(self, buffer: ReplayBuffer) -> dict[str, float]:
        """One auxiliary step of an online encoder (CURL) on a replay batch of states."""
        assert self.online_encoder is not None
        size = self.online_encoder.batch_size
        index = torch.randint(
            0, buffer.size, (size,), generator=self.generator, device=buffer.device
        )
        return self.online_encoder.auxiliary_update(buffer.obs[index], self.generator)

    def _with_online_stats(self, info: dict[str, float]) -> dict[str, float]:
        """Critic stats plus the online encoder's, averaged since the last critic update."""
        if self.online_stats:
            for key in self.online_stats[0]:
                info[key] = float(np.mean([s[key] for s in self.online_stats]))
            self.online_stats.clear()
        return info

    def pair_rewards(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        with torch.no_grad():
            return pseudo_reward(
                self.critic, embed(self.encoder, obs), embed(self.encoder, next_obs)
            )

    def batch_rewards(self, batch: Batch) -> Tensor:
        return self.pair_rewards(batch.obs, batch.next_obs)

    def checkpoint(self, buffer: ReplayBuffer) -> dict[str, Any]:
        """Critic, optimizer, schedule, generator, the online encoder's stats since the last
        critic update and its training state."""
        state: dict[str, Any] = {
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
            "generator": self.generator.get_state(),
            "online_stats": list(self.online_stats),
        }
        if self.online_encoder is not None:
            state["encoder"] = self.online_encoder.training_state()
        return state

    def restore(self, state: dict[str, Any], buffer: ReplayBuffer) -> None:
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = state["updates"]
        self.generator.set_state(state["generator"])
        self.online_stats = list(state["online_stats"])
        if self.online_encoder is not None:
            self.online_encoder.load_training_state(state["encoder"])

    def save(self, out: Path) -> None:
        """The final critic as `out/critic.pt` (a state dict); on a maze2d task also what the
        report's heat map draws, `out/HEATMAP_FILE` (`save_heatmap`): the critic's values on
        the map's grid, computed here because they need the run's encoder, which a clone of
        the repository may not hold, and the expert pairs."""
        state = self.critic.state_dict()
        write_with(out / "critic.pt", lambda tmp: torch.save(state, tmp))
        if self.maze is not None:
            expert = (self.expert_obs.cpu().numpy(), self.expert_next_obs.cpu().numpy())
            save_heatmap(out / HEATMAP_FILE, self.maze, self.at_rest_rewards, *expert)

    def at_rest_rewards(self, points: np.ndarray) -> np.ndarray:
        """(N,) pseudo-rewards of a ball at rest at each (x, y) of `points` (N, 2): the pair
        s = s' = (x, y, 0, 0), so that the reward varies with position alone."""
        device = self.expert_obs.device
        obs = torch.zeros(len(points), self.expert_obs.shape[1], device=device)
        obs[:, :2] = torch.as_tensor(points, dtype=torch.float32, device=device)
        phi = embed(self.encoder, obs)
        with torch.no_grad():
            return pseudo_reward(self.critic, phi, phi).cpu().numpy()

    def evaluation_stats(self, obs: Tensor, next_obs: Tensor) -> dict[str, float]:
        with torch.no_grad():
            x = self.critic.pair_input(embed(self.encoder, obs), embed(self.encoder, next_obs))
            f = self.critic(x)
        return {
            "pseudo_reward": self.critic.reward_transform(f).mean().item(),
            "pseudo_reward_raw": self.critic.reward_transform.expert_score(f).mean().item(),
        }


HEATMAP_FILE = "heatmap.npz"
SAVED_EXPERT_PAIRS = 10_000
"""The most expert pairs the heat map's file keeps to draw the expert's path (1 maze2d
trajectory has at most 800)."""


def save_heatmap(
    path: Path,
    maze: Layout,
    reward: Callable[[np.ndarray], np.ndarray],
    expert_obs: np.ndarray,
    expert_next_obs: np.ndarray,
) -> None:
    """The section 4.1 heat map's data, atomically, as an npz: `reward` (N,), the values of
    `reward(points (N, 2)) -> (N,)` at `points` (N, 2), the points of `maze_grid(maze)`, with
    `walls` (N,), `per_cell` and `maze` (the layout's name); and the expert pairs the critic
    was trained against, `expert_obs` and `expert_next_obs` (M, 4), the first
    SAVED_EXPERT_PAIRS of `expert_pairs` (their number), to draw the expert's path."""
    from lwail.envs.maze2d import HEATMAP_PER_CELL, maze_grid

    points, walls, _ = maze_grid(maze, HEATMAP_PER_CELL)
    arrays = {
        "points": points,
        "reward": np.asarray(reward(points), dtype=np.float64),
        "walls": walls,
        "per_cell": np.array(HEATMAP_PER_CELL),
        "maze": np.array(maze.name),
        "expert_obs": np.asarray(expert_obs[:SAVED_EXPERT_PAIRS], dtype=np.float32),
        "expert_next_obs": np.asarray(expert_next_obs[:SAVED_EXPERT_PAIRS], dtype=np.float32),
        "expert_pairs": np.array(len(expert_obs)),
    }
    # through a file object: np.savez would append ".npz" to the temporary file's name
    write_with(path, lambda tmp: _savez(tmp, arrays))


def _savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with path.open("wb") as file:
        np.savez(file, **arrays)
