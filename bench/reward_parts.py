"""Where a MuJoCo task's reward comes from, per step: fixed action schemes beside the expert data.

Usage: python bench/reward_parts.py TASK [--episodes N]

A state-only imitator (LWAIL, PWIL on states) is never told what its actions cost. This shows
what the task's control cost can take from the true reward: each scheme below is rolled out for
N episodes and its reward split into the env's own `reward_*` terms (gymnasium's MuJoCo info).
The imitated expert episode (the release's rule, as the runs use it) is given from its stored
rewards and actions: its control cost is the env's weight times the squared actions.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from lwail.data.demonstrations import expert_dataset_id, select_trajectories
from lwail.data.store import load_episodes
from lwail.tasks import Task, get_task

Scheme = Callable[[np.random.Generator, int], np.ndarray]
SCHEMES: dict[str, Scheme] = {
    "zero actions": lambda rng, dim: np.zeros(dim),
    "uniform random": lambda rng, dim: rng.uniform(-1.0, 1.0, dim),
    "random signs (saturated)": lambda rng, dim: rng.choice([-1.0, 1.0], dim),
}


def rollout_parts(task: Task, scheme: Scheme, episodes: int) -> tuple[dict[str, float], float]:
    """Mean per-step value of each `reward_*` info term, and the mean episode length."""
    env = task.make_env()
    rng = np.random.default_rng(0)
    sums: dict[str, float] = {}
    steps = 0
    for episode in range(episodes):
        env.reset(seed=episode)
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(scheme(rng, task.act_dim))
            for key, value in info.items():
                if key.startswith("reward_"):
                    sums[key] = sums.get(key, 0.0) + float(value)
            sums["reward"] = sums.get("reward", 0.0) + float(reward)
            steps += 1
            done = terminated or truncated
    env.close()
    return {key: total / steps for key, total in sums.items()}, steps / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    task = get_task(args.task)

    rows = {name: rollout_parts(task, scheme, args.episodes) for name, scheme in SCHEMES.items()}
    keys = sorted({key for parts, _ in rows.values() for key in parts})
    print(f"{task.name} ({task.env_id}), per step; {args.episodes} episodes a scheme\n")
    print("| actions | " + " | ".join(keys) + " | episode length |")
    print("| --- " * (len(keys) + 2) + "|")
    for name, (parts, length) in rows.items():
        print(f"| {name} | " + " | ".join(f"{parts[k]:.2f}" for k in keys) + f" | {length:.0f} |")

    env = task.make_env()
    ctrl_weight = float(env.unwrapped._ctrl_cost_weight)
    env.close()
    [expert] = select_trajectories(load_episodes(expert_dataset_id(task), task), 1)
    ctrl = ctrl_weight * float(np.mean(np.sum(np.square(expert.actions), axis=1)))
    print(
        f"\nimitated expert episode: reward {expert.episode_return / len(expert):.2f} a step "
        f"over {len(expert)} steps; control cost {ctrl:.2f} a step "
        f"(weight {ctrl_weight} x squared actions), mean |action| "
        f"{float(np.mean(np.abs(expert.actions))):.2f}"
    )


if __name__ == "__main__":
    main()
