"""Does the next state ICVF bootstraps from at a terminal transition decide whether its values
stay bounded? Hopper's ICVF on our transitions (next state at a fall: the fallen state, seen by
no update as s) against the same data laid out as D4RL's `qlearning_dataset` lays it out (the
authors' port reads it so): each next state is the next row's state, so at a fall it is the next
episode's reset state, and a time-limit step is dropped. Same seed, config and steps.

    python results/checks/icvf-terminal-next-states/run.py LAYOUT STEPS  (LAYOUT: ours | d4rl)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lwail.data.demonstrations import transitions
from lwail.data.random import random_dataset
from lwail.data.store import load_episodes
from lwail.rl.icvf import ICVFConfig
from lwail.tasks import get_task
from lwail.training.encoder_check import ProbeStates, embedding_numbers, velocity_count
from lwail.training.icvf_training import train_icvf


def d4rl_layout(episodes):
    """D4RL's qlearning_dataset over the episodes flattened: next_obs[i] = obs[i + 1]; a step
    cut by the time limit is skipped; ends where the next row does not follow or at a fall."""
    flat = np.concatenate([ep.observations[:-1] for ep in episodes]).astype(np.float32)
    terminals = np.concatenate([ep.terminations for ep in episodes])
    timeouts = np.concatenate([ep.truncations for ep in episodes])
    keep = ~timeouts[:-1]
    obs, next_obs = flat[:-1][keep], flat[1:][keep]
    terms = terminals[:-1][keep]
    ends = np.zeros(len(obs), bool)
    ends[:-1] = np.linalg.norm(obs[1:] - next_obs[:-1], axis=1) > 1e-6
    ends |= terms
    ends[-1] = True
    return obs, next_obs, ends


layout, steps = sys.argv[1], int(sys.argv[2])
task = get_task("hopper")
episodes = load_episodes(random_dataset(task), task)
if layout == "ours":
    data = transitions(episodes)
    obs, next_obs, ends = data.observations, data.next_observations, data.trajectory_ends
else:
    obs, next_obs, ends = d4rl_layout(episodes)
probe = ProbeStates.sample(obs, next_obs, velocity_count(task))
_, log = train_icvf(
    obs, next_obs, ends, steps, ICVFConfig(), seed=0, progress=False,
    on_log=lambda step, phi: embedding_numbers(phi, probe), log_every=5000,
)
out = Path(__file__).with_name(f"{layout}-{steps}.json")
out.write_text(json.dumps([r for r in log if r["step"] % 5000 == 0], indent=1))
for row in log:
    if row["step"] % 5000 == 0:
        print(row["step"], round(row["icvf/loss"], 3), round(row["icvf/value"], 2), flush=True)
