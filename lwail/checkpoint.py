"""Mid-run checkpoints: a run's whole state at its last evaluation, from which the same command
resumes it as if it had never stopped.

`<run>/checkpoint.pt` (`CHECKPOINT`) is rewritten atomically after every evaluation
of the off-policy loop (`lwail.training.loop`: LWAIL and its variants, TD3, PWIL, IQ-Learn),
and deleted when the run completes (`--keep-checkpoint` keeps it). It
holds tensors (numpy arrays become tensors) and plain containers only, and loads with
`torch.load(weights_only=True)`: a checkpoint cannot run code. It carries its run's identity
(`identity`: the format, the method, a hash of the recorded config), and its step is its last
evaluation's: a checkpoint of another run, copied in, or edited, is refused before the run
resumes (`check_checkpoint`). Every loop saves here the step,
the run's curve and train rows and wall time, its pending train.csv means, torch's global RNGs
and the training env between two steps (`env_state`); the loop adds its own parts: the
learner (networks, optimizers, counters, generator), the replay buffer's filled rows, the reward
source's state (`RewardSource.checkpoint`), its numpy generator.

The PPO-based baselines (GAIL, AIRL and GAIL on ICVF in `baselines.imitation_methods`, WDAIL
and WDAIL on ICVF in `baselines.wdail`, LWAIL+PPO in `baselines.lwail_ppo`) save here too, at
the evaluations that start their rollouts, but resume less exactly: their vectorized envs start
new episodes (`baselines.common.ppo_state` says what else differs). BC saves none and starts
over (`baselines.imitation_methods`).

Not saved, since the config rebuilds them as they were: the frozen encoder, the expert data,
the evaluation env (every evaluation reseeds it) and LWAIL's cached embeddings (recomputed from
the buffer, `WassersteinReward.restore`).

A resumed run computes the numbers an uninterrupted one does, so its curve.csv and train.csv
are the same bytes but for wall times (tests/test_checkpoint.py), on the same machine, library
versions and thread count (elsewhere float rounding may differ, as it would for any rerun).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import mujoco
import numpy as np
import torch
from tqdm import tqdm

from lwail.errors import UserError
from lwail.io import write_with

if TYPE_CHECKING:
    from lwail.runs import Run, TrainStats

CHECKPOINT = "checkpoint.pt"
"""A resumable run's state at its last evaluation (`lwail.checkpoint`), in its folder
until the run completes."""

FORMAT = 2
"""The checkpoint layout this version writes and reads; 2 added `identity`."""


def identity(run: Run) -> dict[str, Any]:
    """What makes a checkpoint `run`'s: the format, the method and the SHA-256 of the config
    (its JSON, as config.json records it)."""
    config = json.dumps(run.config, sort_keys=True, default=str)
    return {
        "format": FORMAT,
        "method": run.method,
        "config_sha256": hashlib.sha256(config.encode()).hexdigest(),
    }


def save_checkpoint(
    run: Run, step: int, stats_log: TrainStats | None, parts: dict[str, Any]
) -> None:
    """The state after the evaluation at `step`: what every loop shares, and the loop's own
    `parts` (names of its choosing, read back by `load_checkpoint`). `stats_log` is None where
    a library's logger writes train.csv (SB3's PPO, `baselines.common.TrainLog`)."""
    state = {
        "format": FORMAT,
        "identity": identity(run),
        "step": step,
        "run": run.state_dict(),
        "train_stats": stats_log.state_dict() if stats_log is not None else None,
        "torch_rng": torch.get_rng_state(),
        "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else None,
        **parts,
    }
    write_with(run.out / CHECKPOINT, lambda tmp: torch.save(state, tmp))


def _read(path: Path, mmap: bool = False) -> Any:
    try:
        return torch.load(path, weights_only=True, mmap=mmap)
    except Exception as exc:  # cut short or foreign: only a fresh start is left
        raise UserError(
            f"cannot read checkpoint {path}: {type(exc).__name__}; pass --force to start over"
        ) from None


def _check_state(run: Run, path: Path, state: Any) -> None:
    """A UserError unless `state` is a checkpoint of `run` in this version's format whose
    step is that of its last evaluation (every loop saves it right after evaluating)."""
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise UserError(f"{path} is not a checkpoint this version reads; pass --force")
    theirs, ours = state.get("identity"), identity(run)
    if theirs != ours:
        same_method = isinstance(theirs, dict) and theirs.get("method") == ours["method"]
        whose = f"another {ours['method']} config" if same_method else f"not {ours['method']}"
        raise UserError(
            f"{path} is a checkpoint of another run ({whose}); pass --force to start over, or "
            "another --out"
        )
    try:
        last = state["run"]["curve"][-1]["step"]
    except (KeyError, IndexError, TypeError):
        last = None
    if state.get("step") != last:
        raise UserError(
            f"{path} says step {state.get('step')!r} but its curve ends at step {last!r} "
            "(changed since it was saved); pass --force to start over"
        )


def check_checkpoint(run: Run) -> None:
    """Refuse the run folder's checkpoint unless it is `run`'s (`_check_state`), before the run
    begins: its tensors are mapped, not read."""
    path = run.out / CHECKPOINT
    _check_state(run, path, _read(path, mmap=True))


def load_checkpoint(run: Run, stats_log: TrainStats | None) -> dict[str, Any]:
    """The run folder's checkpoint, with the shared parts restored: the run's rows and wall
    time, the pending train.csv means, torch's global RNGs; one line says from which step. The
    caller restores its own."""
    path = run.out / CHECKPOINT
    state = _read(path)
    _check_state(run, path, state)
    run.load_state_dict(state["run"], state["step"])
    tqdm.write(f"resuming from step {state['step']} ({path})")  # above a bar, if one is drawn
    if stats_log is not None:
        stats_log.load_state_dict(state["train_stats"])
    torch.set_rng_state(state["torch_rng"])
    if state["cuda_rng"] is not None:
        torch.cuda.set_rng_state_all(state["cuda_rng"])
    return state


def simulation(env: gym.Env) -> Any:
    """The MuJoCo env under `env`'s wrappers: the env itself, or PointMaze's ball
    (`point_env`)."""
    unwrapped = env.unwrapped
    return getattr(unwrapped, "point_env", unwrapped)


def _data_arrays(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
    """MjData's arrays of fixed size: the state and what the last step derived from it. The
    constraint arrays, sized per step (efc_*), are the next step's to recompute."""
    fresh = mujoco.MjData(model)
    arrays = {}
    for name in dir(data):
        value = None if name.startswith("_") else getattr(data, name)
        if isinstance(value, np.ndarray) and value.shape == getattr(fresh, name).shape:
            arrays[name] = value
    return arrays


def _wrappers(env: gym.Env) -> Iterator[gym.Env]:
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def _generators(env: gym.Env) -> list[np.random.Generator]:
    """The env's numpy generators: its own (reset noise), its simulation's if that is another
    env (PointMaze's ball), its action space's."""
    return [env.unwrapped.np_random, simulation(env).np_random, env.action_space.np_random]


def env_state(env: gym.Env, obs: np.ndarray, episode_return: float) -> dict[str, Any]:
    """A MuJoCo task's training env between two steps: MuJoCo's integration state
    (`mj_getState`) and every fixed-size array of its data, since envs read derived ones before
    the next step (Ant's torso position); TimeLimit's step count; wrappers' own state (PWIL's
    coupling, through their `state_dict`); the generators; the current observation and the
    episode's return so far."""
    sim = simulation(env)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    physics = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, sim.data, physics, spec)
    wrappers = []
    for wrapper in _wrappers(env):
        if isinstance(wrapper, gym.wrappers.TimeLimit):
            wrappers.append({"elapsed_steps": wrapper._elapsed_steps})
        else:
            wrappers.append(wrapper.state_dict() if hasattr(wrapper, "state_dict") else {})
    return {
        "physics": torch.from_numpy(physics),
        "data": {
            name: torch.from_numpy(value.copy())
            for name, value in _data_arrays(sim.model, sim.data).items()
        },
        "wrappers": wrappers,
        "generators": [g.bit_generator.state for g in _generators(env)],
        "obs": torch.from_numpy(np.array(obs)),
        "episode_return": episode_return,
    }


def restore_env(env: gym.Env, state: dict[str, Any], seed: int) -> tuple[np.ndarray, float]:
    """Put `env_state`'s state into a fresh env of the same task; returns the observation and
    the episode's return. The env is first reset as the loop resets it, so that every wrapper
    has seen a reset; what the reset drew is then overwritten."""
    env.reset(seed=seed)
    sim = simulation(env)
    mujoco.mj_setState(
        sim.model, sim.data, state["physics"].numpy(), mujoco.mjtState.mjSTATE_INTEGRATION
    )
    for name, value in state["data"].items():
        target = getattr(sim.data, name)
        if target.shape == value.shape:  # a constraint array empty at both times, or not
            target[...] = value.numpy()
    for wrapper, saved in zip(_wrappers(env), state["wrappers"], strict=True):
        if isinstance(wrapper, gym.wrappers.TimeLimit):
            wrapper._elapsed_steps = saved["elapsed_steps"]
        elif hasattr(wrapper, "load_state_dict"):
            wrapper.load_state_dict(saved)
    for generator, saved in zip(_generators(env), state["generators"], strict=True):
        generator.bit_generator.state = saved
    return state["obs"].numpy(), state["episode_return"]
