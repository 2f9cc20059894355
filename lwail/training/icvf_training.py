"""Training an ICVF to its budget: the stacked fast path (`lwail.fast.stacked_icvf`, held equal
to `lwail.rl.icvf.ICVF` by tests), resumable checkpoints and a log every 10k steps with ETA.
`lwail icvf train` and an `auto` encoder (`lwail.training.encoders`) train through here."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from lwail.errors import UserError, first_line
from lwail.fast.stacked_icvf import StackedICVF
from lwail.io import write_with
from lwail.progress import duration
from lwail.rl.icvf import ICVF, GoalSampler, ICVFConfig, Phi

CHECKPOINT_FORMAT = "lwail-icvf-checkpoint-1"
CHECKPOINT_EVERY = 5000
"""Steps between checkpoints: at about 12 steps/s on one CPU core, some 7 minutes of work."""
LOSS_LOG_EVERY = 1000


def data_fingerprint(observations: np.ndarray, trajectory_ends: np.ndarray) -> str:
    """What a checkpoint must have been trained on to be resumed: a hash of states and ends."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(np.ascontiguousarray(observations, dtype=np.float32).tobytes())
    digest.update(np.ascontiguousarray(trajectory_ends, dtype=bool).tobytes())
    return digest.hexdigest()


def train_icvf(
    observations: np.ndarray,
    next_observations: np.ndarray,
    trajectory_ends: np.ndarray,
    steps: int,
    config: ICVFConfig = ICVFConfig(),  # noqa: B008 (frozen, so one shared default is safe)
    seed: int = 0,
    device: str = "cpu",
    progress: bool = True,
    checkpoint: Path | None = None,
    on_log: Callable[[int, Phi], dict[str, float]] | None = None,
    log_every: int = 10_000,
    checkpoint_every: int = CHECKPOINT_EVERY,
) -> tuple[StackedICVF, list[dict[str, float]]]:
    """Train an ICVF for `steps` gradient steps; returns it (`.phi()` is what LWAIL keeps) and
    the log: the batch's loss stats every 1000 steps, and every `log_every` steps what
    `on_log(step, phi)` measures of phi (the encoder check's numbers,
    `lwail.training.encoder_check`).

    It runs the stacked ensemble (`lwail.fast.stacked_icvf`, equal to `ICVF` here). With
    `checkpoint`, its whole state (networks, targets, Adam, the sampler's generator, the log) is
    written there every `checkpoint_every` steps, and a call with the same data, config and seed
    resumes from it: the result equals an uninterrupted run's bit for bit. The caller removes it.
    Seeded by `seed` alone, in a forked RNG: training leaves the caller's random state as it was.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = StackedICVF(ICVF(observations.shape[1], config)).to(device)
    rng = np.random.default_rng(seed)
    sampler = GoalSampler(observations, next_observations, trajectory_ends, config, rng, device)
    identity = {
        "format": CHECKPOINT_FORMAT,
        "config": asdict(config),
        "data": data_fingerprint(observations, trajectory_ends),
        "seed": seed,
    }
    log: list[dict[str, float]] = []
    done, earlier_s = 0, 0.0
    if checkpoint is not None and checkpoint.is_file():
        state = read_checkpoint(checkpoint, device)
        if state.get("identity") != identity:
            raise UserError(
                f"{checkpoint} is the checkpoint of another ICVF (other data, config or seed); "
                "delete it to start over"
            )
        if state["step"] > steps:
            raise UserError(f"{checkpoint} is at step {state['step']}, past --steps {steps}")
        model.load_training_state(state["model"])
        rng.bit_generator.state = json.loads(state["sampler_rng"])
        log, done, earlier_s = state["log"], state["step"], state["wall_time_s"]
        print(f"resuming ICVF from step {done} ({checkpoint})")
    start = time.time()
    bar = tqdm(
        range(done + 1, steps + 1),
        desc="icvf",
        disable=not progress,
        mininterval=2.0,
        initial=done,
        total=steps,
    )
    for step in bar:
        info = model.update(sampler.sample(config.batch_size))
        if step % LOSS_LOG_EVERY == 0 or step == steps:
            row = {"step": step, **{key: value.item() for key, value in info.items()}}
            if on_log is not None and (step % log_every == 0 or step == steps):
                row.update(on_log(step, model.phi()))
                rate = (step - done) / max(time.time() - start, 1e-9)
                tqdm.write(log_line(row, steps, rate))  # on its own line, above the bar
            log.append(row)
            bar.set_postfix(loss=f"{row['icvf/loss']:.4f}")
        if checkpoint is not None and step % checkpoint_every == 0 and step < steps:
            state = {
                "identity": identity,
                "step": step,
                "model": model.training_state(),
                "sampler_rng": json.dumps(rng.bit_generator.state),
                "log": log,
                "wall_time_s": earlier_s + time.time() - start,
            }
            write_with(checkpoint, lambda tmp, state=state: torch.save(state, tmp))
    bar.close()
    if log:
        log[-1]["wall_time_s"] = round(earlier_s + time.time() - start, 1)
    return model, log


def read_checkpoint(path: Path, device: str) -> dict[str, Any]:
    """A checkpoint `train_icvf` wrote, loaded weights-only; anything else is refused."""
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise UserError(f"cannot read ICVF checkpoint {path}: {first_line(exc)}") from None
    if not isinstance(state, dict) or state.get("identity", {}).get("format") != CHECKPOINT_FORMAT:
        raise UserError(f"{path} is not an ICVF checkpoint; delete it to start over")
    return state


def log_line(row: dict[str, float], steps: int, rate: float) -> str:
    """One line every `log_every` steps: the loss, the check's numbers, rate and ETA."""
    numbers = " | ".join(
        f"{key} {value:.3f}" for key, value in row.items() if key not in ("step", "wall_time_s")
    )
    eta = duration((steps - row["step"]) / max(rate, 1e-9))
    return f"icvf step {row['step']}/{steps} | {numbers} | {rate:.1f} steps/s | ETA {eta}"
