import numpy as np
import pytest

from lwail.tasks import get_task
from lwail.training.evaluation import evaluate


def test_evaluation_reports_the_squared_action_norm_per_step_it_sent_the_env():
    """The column that tells a policy's control cost apart from its progress (Ant's imitators,
    results/checks/reward-parts/): the mean over every step of every episode of sum(a^2)."""
    task = get_task("hopper")
    rng = np.random.default_rng(0)
    sent: list[np.ndarray] = []

    def policy(obs: np.ndarray) -> np.ndarray:
        sent.append(rng.uniform(-1.0, 1.0, task.act_dim))
        return sent[-1]

    stats = evaluate(policy, task.make_env(), task, episodes=2, seed=100)
    assert len(sent) == 2 * stats["episode_length"]
    assert stats["action_square_per_step"] == pytest.approx(
        float(np.mean(np.sum(np.square(sent), axis=1)))
    )
    still = evaluate(lambda obs: np.zeros(task.act_dim), task.make_env(), task, 1, seed=100)
    assert still["action_square_per_step"] == 0.0
