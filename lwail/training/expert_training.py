"""`lwail expert train`: an expert policy for recording demonstrations, trained with TD3 on the
true reward (the bundled `lwail/bundled/experts/hopper-td3.pt` was made so; see the README
beside it)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from lwail.config import OffPolicyConfig, to_dict, validate
from lwail.rl.rewards import EnvReward
from lwail.rl.td3 import TD3, save_actor
from lwail.runs import Run, read_status
from lwail.training.loop import train_off_policy


def train_expert(config: OffPolicyConfig, run_dir: Path, actor_path: Path, command: str) -> Path:
    """`lwail expert train`: TD3 on the true reward, saving the actor of its best evaluation
    (weights only) with its provenance, for `lwail data expert --policy`.

    The best evaluation, not the last, because TD3's Hopper return swings by thousands between
    evaluations; the demonstrations recorded from the file report its return afresh.
    """
    validate(config)
    run = Run(run_dir, "expert-td3", to_dict(config), force=True)
    best: dict[str, Any] = {"return": -math.inf}

    def keep_best(step: int, stats: dict[str, float], agent: TD3) -> None:
        if stats["return"] > best["return"]:
            state = {k: v.detach().cpu().clone() for k, v in agent.actor.state_dict().items()}
            best.update(step=step, state=state, **stats)

    agent = train_off_policy(config, EnvReward(), run, progress=True, on_evaluation=keep_best)
    status = read_status(run_dir) or {}
    actor = agent.actor.cpu()
    actor.load_state_dict(best["state"])
    save_actor(
        actor,
        actor_path,
        {
            "task": config.task,
            "steps": config.total_steps,
            "seed": config.seed,
            "command": command,
            "run": str(run_dir),
            "selected": "best evaluation",
            "best_step": best["step"],
            "best_return": best["return"],
            "best_normalized_score": best["normalized_score"],
            "eval_episodes": config.eval_episodes,
            "final_return": status.get("final_return"),
            "final_normalized_score": status.get("final_normalized_score"),
            "wall_time_s": status.get("wall_time_s"),
        },
    )
    return actor_path
