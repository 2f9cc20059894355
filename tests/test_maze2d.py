"""maze2d: D4RL's mazes and goals on PointMaze, the fixed-start wrapper, the scripted expert."""

from __future__ import annotations

import numpy as np
import pytest

from lwail.envs.maze2d import GOAL_RADIUS, LAYOUTS, WaypointController
from lwail.tasks import get_task

# D4RL's maze strings (d4rl/pointmaze/maze_model.py), rows separated by '\'.
D4RL = {
    "UMaze": "#####\\#GOO#\\###O#\\#OOO#\\#####",
    "Medium": "########\\#OO##OO#\\#OO#OOO#\\##OOO###\\#OO#OOO#\\#O#OO#O#\\#OOO#OG#\\########",
    "Large": "############\\#OOOO#OOOOO#\\#O##O#O#O#O#\\#OOOOOO#OOO#\\#O####O###O#"
    "\\#OO#O#OOOOO#\\##O#O#O#O###\\#OO#OOO#OGO#\\############",
}
TASK_OF = {"UMaze": "maze2d-umaze", "Medium": "maze2d-medium", "Large": "maze2d-large"}


@pytest.mark.parametrize("maze", list(D4RL))
def test_layouts_are_d4rls_mazes_with_d4rls_goal(maze):
    rows = D4RL[maze].split("\\")
    layout = LAYOUTS[maze]
    assert layout.grid == tuple(tuple(int(c == "#") for c in row) for row in rows)
    (goal,) = [(i, j) for i, row in enumerate(rows) for j, c in enumerate(row) if c == "G"]
    assert layout.goal == goal
    assert layout.free(layout.start) and layout.start != layout.goal


@pytest.mark.parametrize("maze", list(D4RL))
def test_cell_coordinates_match_pointmaze(maze):
    env = get_task(TASK_OF[maze]).make_env()
    pointmaze = env.unwrapped.maze
    layout = LAYOUTS[maze]
    for i, row in enumerate(layout.grid):
        for j in range(len(row)):
            xy = layout.cell_to_xy((i, j))
            assert np.allclose(xy, pointmaze.cell_rowcol_to_xy(np.array([i, j])))
            assert layout.xy_to_cell(xy) == (i, j)


def test_reset_fixes_start_and_goal_and_is_seeded():
    env = get_task("maze2d-medium").make_env()
    layout = LAYOUTS["Medium"]
    starts = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        assert obs.shape == (4,) and np.all(obs[2:] == 0)
        offset = obs[:2] - layout.cell_to_xy(layout.start)
        assert np.all(np.abs(offset) <= 0.4)
        assert np.allclose(env.unwrapped.goal, layout.cell_to_xy(layout.goal))
        starts.append(obs[:2])
    assert np.std(starts, axis=0).min() > 0.1  # the start noise is there
    again, _ = env.reset(seed=3)
    assert np.array_equal(again[:2], starts[3])


@pytest.mark.parametrize("maze", list(D4RL))
def test_waypoint_controller_reaches_the_goal_and_stays(maze):
    task = get_task(TASK_OF[maze])
    env = task.make_env()
    controller = WaypointController(maze)
    obs, _ = env.reset(seed=0)
    rewards, done = [], False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(controller(obs))
        assert not terminated  # D4RL maze2d: the episode goes on at the goal
        rewards.append(reward)
        done = truncated
    assert len(rewards) == task.max_episode_steps
    first = rewards.index(1.0)
    assert first < task.max_episode_steps / 2
    assert all(rewards[first + 10 :])  # it settles on the goal
    assert np.linalg.norm(obs[:2] - env.unwrapped.goal) <= GOAL_RADIUS
    assert task.normalized_score(sum(rewards)) > 100


def test_umaze_goal_is_reached_quickly():
    env = get_task("maze2d-umaze").make_env()
    controller = WaypointController("UMaze")
    obs, _ = env.reset(seed=1)
    for _ in range(150):
        obs, reward, *_ = env.step(controller(obs))
    assert reward == 1.0


def test_noisy_controller_is_reproducible_and_bounded():
    obs = np.array([0.3, -0.2, 1.0, 0.5])
    a = WaypointController("Large", noise=0.5, rng=np.random.default_rng(7))
    b = WaypointController("Large", noise=0.5, rng=np.random.default_rng(7))
    actions = np.array([a(obs) for _ in range(50)])
    assert np.array_equal(actions, np.array([b(obs) for _ in range(50)]))
    assert actions.dtype == np.float32 and np.all(np.abs(actions) <= 1.0)
    assert len(np.unique(actions[:, 0])) > 1


def test_dense_maze_rewards_exp_of_minus_the_distance_to_the_goal():
    env = get_task("maze2d-medium-dense").make_env()
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(np.zeros(2, dtype=np.float32))
    goal = LAYOUTS["Medium"].cell_to_xy(LAYOUTS["Medium"].goal)
    assert reward == pytest.approx(np.exp(-np.linalg.norm(obs[:2] - goal)))
    assert 0 < reward < 1


def test_random_data_starts_all_over_the_maze():
    from lwail.data.random import collect_random
    from lwail.envs.maze2d import free_cells

    maze = LAYOUTS["Medium"]
    episodes = collect_random(get_task("maze2d-medium"), 6000, seed=0)  # 10 episodes of 600
    starts = {maze.xy_to_cell(ep.observations[0, :2]) for ep in episodes}
    assert len(starts) >= 5 and starts <= set(free_cells(maze))
    env = get_task("maze2d-medium").make_env()
    with pytest.raises(ValueError, match="not free"):
        env.reset(seed=0, options={"start_cell": (0, 0)})  # a wall
