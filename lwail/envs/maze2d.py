"""D4RL maze2d on gymnasium-robotics PointMaze v3: fixed start and goal, flat state, expert.

Cells are (row, col) indices into the maze map. PointMaze's maps are D4RL's maze strings read
row by row (same padding walls), so a D4RL cell index is a PointMaze cell index. Positions are
PointMaze's metres: x grows with the column, y shrinks with the row, the maze centred on 0 (D4RL's
qpos was (row, col) itself, so coordinates differ between the two but cells do not).
"""

from __future__ import annotations

import contextlib
import io
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

# Importing gymnasium_robotics registers PointMaze_*-v3 for gym.make; it also prints a notice
# about the Adroit tasks to stderr on every import, which says nothing about these tasks.
with contextlib.redirect_stderr(io.StringIO()):
    from gymnasium_robotics.envs.maze import maps

Cell = tuple[int, int]

GOAL_RADIUS = 0.5
"""D4RL counts a step as rewarded within 0.5 of the target (PointMaze uses 0.45); the reference
scores are D4RL's, so the wrapper keeps D4RL's radius."""


@dataclass(frozen=True)
class Layout:
    """A maze map (1 = wall) with the fixed start and goal cells of the D4RL maze2d task."""

    name: str
    grid: tuple[tuple[int, ...], ...]
    start: Cell
    goal: Cell

    def free(self, cell: Cell) -> bool:
        row, col = cell
        inside = 0 <= row < len(self.grid) and 0 <= col < len(self.grid[0])
        return inside and self.grid[row][col] != 1

    def cell_to_xy(self, cell: Cell) -> np.ndarray:
        """Centre of a cell in PointMaze metres (as PointMaze's `cell_rowcol_to_xy`)."""
        rows, cols = len(self.grid), len(self.grid[0])
        return np.array([cell[1] + 0.5 - cols / 2, rows / 2 - cell[0] - 0.5])

    def xy_to_cell(self, xy: np.ndarray) -> Cell:
        rows, cols = len(self.grid), len(self.grid[0])
        return int(np.floor(rows / 2 - xy[1])), int(np.floor(xy[0] + cols / 2))


def _grid(maze_map: list[list[Any]]) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(1 if v == 1 else 0 for v in row) for row in maze_map)


# Goals are D4RL's 'G' cells (d4rl/pointmaze/maze_model.py); the start is the release's (1, 1).
# In U_MAZE the 'G' is (1, 1) itself, so the start moves to the far end of the U, (3, 1).
LAYOUTS: dict[str, Layout] = {
    "UMaze": Layout("UMaze", _grid(maps.U_MAZE), start=(3, 1), goal=(1, 1)),
    "Medium": Layout("Medium", _grid(maps.MEDIUM_MAZE), start=(1, 1), goal=(6, 6)),
    "Large": Layout("Large", _grid(maps.LARGE_MAZE), start=(1, 1), goal=(7, 9)),
}


def layout(maze: str) -> Layout:
    """The layout of PointMaze maze `maze` ('UMaze', 'Medium' or 'Large')."""
    return LAYOUTS[maze]


def layout_of_env(env_id: str) -> Layout | None:
    """The layout of a PointMaze env id ('PointMaze_Medium-v3' -> Medium's), else None."""
    if not env_id.startswith("PointMaze_"):
        return None
    return LAYOUTS.get(env_id.removeprefix("PointMaze_").rsplit("-v", 1)[0])


HEATMAP_PER_CELL = 12
"""Sample points per cell side of the reward heat map's grid (section 4.1)."""


def maze_grid(
    maze: Layout, per_cell: int = HEATMAP_PER_CELL
) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """Cell-centred (x, y) sample points over the whole maze in PointMaze metres: the points as
    (H*W, 2), whether each lies in a wall (H*W,), and the image extent (left, right, bottom,
    top)."""
    rows, cols = len(maze.grid), len(maze.grid[0])
    xs = (np.arange(cols * per_cell) + 0.5) / per_cell - cols / 2
    ys = rows / 2 - (np.arange(rows * per_cell) + 0.5) / per_cell
    x, y = np.meshgrid(xs, ys)
    points = np.stack([x.ravel(), y.ravel()], axis=1)
    row_index = np.floor(rows / 2 - points[:, 1]).astype(int)
    col_index = np.floor(points[:, 0] + cols / 2).astype(int)
    walls = np.asarray(maze.grid)[row_index, col_index] == 1
    return points, walls, (-cols / 2, cols / 2, -rows / 2, rows / 2)


def env_kwargs(maze: str) -> dict[str, Any]:
    """gym.make keyword arguments for PointMaze_<maze>-v3 as D4RL maze2d.

    The episode does not end at the goal (D4RL's return counts the steps spent there) and the
    goal stays put after it is reached; the reward is sparse.
    """
    layout(maze)  # fail early on an unknown maze
    return {"continuing_task": True, "reset_target": False, "reward_type": "sparse"}


class D4RLMaze(gym.Wrapper):
    """Fixed start and goal, flat (x, y, vx, vy) observation, D4RL's sparse or dense reward.

    reset: the goal sits exactly on the goal cell's centre (PointMaze adds uniform noise, D4RL's
    target is fixed); the ball starts at the start cell's centre plus N(0, start_noise) per axis
    (the release's start noise), clipped so that the ball stays inside its cell, at rest.
    `options={"start_cell": (row, col)}` starts it in another free cell (the random data).
    Reward: sparse, 1 within GOAL_RADIUS of the goal; dense, exp(-distance to the goal) (D4RL's
    maze2d-*-dense, which the release's TD3 runs of Table 10 used).
    """

    def __init__(
        self, env: gym.Env, maze_layout: Layout, start_noise: float = 0.3, dense: bool = False
    ) -> None:
        super().__init__(env)
        self.layout = maze_layout
        self.start_noise = start_noise
        self.dense = dense
        self.goal_xy = maze_layout.cell_to_xy(maze_layout.goal)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        start = tuple((options or {}).get("start_cell", self.layout.start))
        if not self.layout.free(start):
            raise ValueError(f"start cell {start} is not free in the {self.layout.name} maze")
        cells = {"reset_cell": np.array(start), "goal_cell": np.array(self.layout.goal)}
        _, info = self.env.reset(seed=seed, options=cells)
        maze = self.env.unwrapped
        maze.goal = self.goal_xy.copy()
        maze.update_target_site_pos()
        # A ball of radius 0.1 in a unit cell: offsets beyond 0.4 would start it inside a wall.
        offset = np.clip(self.np_random.normal(0.0, self.start_noise, size=2), -0.4, 0.4)
        qpos = self.layout.cell_to_xy(start) + offset
        maze.point_env.set_state(qpos, np.zeros(2))
        return self._obs(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        _, _, terminated, truncated, info = self.env.step(action)
        obs = self._obs()
        distance = float(np.linalg.norm(obs[:2] - self.goal_xy))
        reward = float(np.exp(-distance)) if self.dense else float(distance <= GOAL_RADIUS)
        return obs, reward, terminated, truncated, info

    def _obs(self) -> np.ndarray:
        data = self.env.unwrapped.point_env.data
        return np.concatenate([data.qpos, data.qvel]).astype(np.float64)


def wrapper(maze: str, dense: bool = False) -> Callable[[gym.Env], gym.Env]:
    """The wrapper for PointMaze_<maze>-v3 that makes it D4RL's maze2d task (sparse or dense)."""
    maze_layout = layout(maze)
    return lambda env: D4RLMaze(env, maze_layout, dense=dense)


def free_cells(maze_layout: Layout) -> list[Cell]:
    """Every cell of the maze that is not a wall, row by row."""
    rows, cols = len(maze_layout.grid), len(maze_layout.grid[0])
    return [(r, c) for r in range(rows) for c in range(cols) if maze_layout.free((r, c))]


def random_starts(maze: str) -> Callable[[np.random.Generator], dict[str, Any]]:
    """Reset options starting the ball in a uniformly random free cell: random-action episodes
    from the fixed start stay near it, while D4RL's maze2d data (and so the ICVF trained on it)
    cover the whole maze (results/checks/maze2d-coverage.md)."""
    cells = free_cells(layout(maze))
    return lambda rng: {"start_cell": cells[int(rng.integers(len(cells)))]}


class WaypointController:
    """D4RL's scripted maze2d expert: PD control toward the next cell of a shortest path.

    The path is a breadth-first search over free cells (4-neighbours) from the goal, so the
    controller needs no memory: from the cell the ball is in it heads for the centre of the
    neighbour closest to the goal, and in the goal cell for the goal itself. Gains are D4RL's
    (action = 10 * (target - position) - 1 * velocity), clipped to the action bounds [-1, 1].
    """

    def __init__(
        self,
        maze: str,
        *,
        p_gain: float = 10.0,
        d_gain: float = 1.0,
        noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.layout = layout(maze)
        self.p_gain, self.d_gain, self.noise = p_gain, d_gain, noise
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.distance = self._bfs(self.layout.goal)

    def _bfs(self, goal: Cell) -> dict[Cell, int]:
        distance = {goal: 0}
        queue = deque([goal])
        while queue:
            cell = queue.popleft()
            for nxt in self._neighbours(cell):
                if nxt not in distance:
                    distance[nxt] = distance[cell] + 1
                    queue.append(nxt)
        return distance

    def _neighbours(self, cell: Cell) -> list[Cell]:
        row, col = cell
        steps = ((row - 1, col), (row + 1, col), (row, col - 1), (row, col + 1))
        return [c for c in steps if self.layout.free(c)]

    def _cell(self, xy: np.ndarray) -> Cell:
        cell = self.layout.xy_to_cell(xy)
        if cell in self.distance:
            return cell
        # Pressed into a wall by a contact: use the nearest reachable cell.
        return min(
            self.distance, key=lambda c: float(np.linalg.norm(self.layout.cell_to_xy(c) - xy))
        )

    def waypoint(self, xy: np.ndarray) -> np.ndarray:
        """Where the ball at `xy` should head now (metres)."""
        cell = self._cell(xy)
        if cell == self.layout.goal:
            return self.layout.cell_to_xy(cell)
        nxt = min(self._neighbours(cell), key=lambda c: self.distance.get(c, np.inf))
        return self.layout.cell_to_xy(nxt)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (2,) float32 for a flat observation (x, y, vx, vy)."""
        position, velocity = obs[:2], obs[2:4]
        action = self.p_gain * (self.waypoint(position) - position) - self.d_gain * velocity
        if self.noise > 0:
            action = action + self.rng.normal(0.0, self.noise, size=2)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
