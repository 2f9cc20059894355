"""What LWAIL's critic sees: a state encoder phi, chosen by name or path.

`auto` is the task's ICVF phi at the run's ICVF budget (`icvf_steps`; the paper's is the task's
own, `Task.paper_icvf_steps`): one cached under `.cache/encoders/` if the user trained it, else
the one the project ships under `lwail/bundled/encoders/` if it was trained at that budget, else
one trained now on the task's random dataset, if that is short (at most AUTO_TRAIN_MAX_STEPS). A
longer one is never trained inside a run, nor replaced by a shorter-trained one: the run is refused
with the command that makes it (docs/decisions/icvf-budget.md).
`none` is the identity (raw states); `pwdice` and `curl` are Table 5's contrastive embeddings
(`lwail.rl.contrastive`). A path loads any saved phi, the authors' included.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from lwail.config import EncoderConfig
from lwail.data.random import D4RL_SIZE, random_dataset_id
from lwail.errors import UserError
from lwail.paths import cache_dir, package_file
from lwail.rl.contrastive import CURLEncoder, load_pwdice, save_pwdice, train_pwdice
from lwail.rl.embedding import Identity
from lwail.rl.icvf import ICVFConfig, Phi, load_encoder, save_encoder
from lwail.tasks import Task
from lwail.training.icvf_training import CHECKPOINT_EVERY, train_icvf

BUNDLED_ENCODERS = package_file("bundled", "encoders")


AUTO_TRAIN_MAX_STEPS = 20_000
"""The longest ICVF `auto` trains inside a run (about 15 CPU-minutes). Longer ones are made
ahead, once per task (`lwail icvf train`), not once per trial of a grid."""


def icvf_steps(config: EncoderConfig, task: Task) -> int:
    """The run's ICVF budget: its `icvf_steps`, else (None) the task's paper budget."""
    return task.paper_icvf_steps if config.icvf_steps is None else config.icvf_steps


def icvf_cache_path(task: Task, steps: int, dataset_size: int, config: ICVFConfig) -> Path:
    """The cache entry of an ICVF phi trained at this budget (`lwail icvf train` writes it)."""
    tag = f"icvf-{steps}steps-{dataset_size}random-{'x'.join(map(str, config.hidden))}"
    return cache_dir() / "encoders" / task.name / f"{tag}.pt"


def encoder_metadata(path: Path) -> dict[str, Any]:
    """What a saved phi says of how it was made (steps, dataset, ...); {} for a bare state dict
    (the authors' files)."""
    payload = torch.load(path, map_location="cpu", weights_only=True)
    return dict(payload.get("metadata", {})) if isinstance(payload, dict) else {}


def encoder_provenance(config: EncoderConfig, task: Task) -> dict[str, Any]:
    """What a run records of the ICVF phi its config names (`auto` or a file): the file, how
    it was made, as the file says, and its encoder check (`encoder_check`: passes, the
    thresholds it fails, its numbers; None if never checked), or for one `auto` is about to
    train, its budget. {} for the other encoders, which their config fields describe.

    With `encoder_check="require"`, a phi that fails the check is refused here, before the run
    writes anything; one never checked is checked now (a minute) and the record kept beside it."""
    if config.encoder in ("none", "pwdice", "curl"):
        return {}
    if config.encoder == "auto":
        steps, size = icvf_steps(config, task), config.random_dataset_size
        path = icvf_encoder_path(task, steps, size, config.icvf)
        planned = {"steps": steps, "dataset": random_dataset_id(task, size)}
        made = encoder_metadata(path) if path.is_file() else planned
    else:
        path = Path(config.encoder)
        load_encoder(path, task.obs_dim)  # a foreign or broken file is refused before any work
        made = encoder_metadata(path)
    check = recorded_check(path, task) if path.is_file() else None
    if config.encoder_check == "require" and path.is_file():
        check = check or checked_now(path, task, config.random_dataset_size)
        if not check["passes"]:
            raise UserError(
                f"encoder {path} is not a trained embedding (fails {', '.join(check['failed'])}; "
                f"`lwail icvf check {path} --task {task.name}`): train one with "
                f"`lwail icvf train {task.name}`, or pass --allow-untrained-encoder to run on it "
                "on purpose"
            )
    return {
        "encoder_path": str(path),
        "encoder_steps": made.get("steps"),
        "encoder_dataset": made.get("dataset"),
        "encoder_check": None
        if check is None
        else {key: check[key] for key in ("passes", "failed", "numbers")},
    }


def checked_now(path: Path, task: Task, dataset_size: int) -> dict[str, Any]:
    """Run the check and keep its record beside the encoder where that folder is writable."""
    from lwail.io import write_json

    print(f"checking encoder {path} (lwail icvf check)")
    record = check_encoder(path, task, dataset_size)
    with contextlib.suppress(OSError):
        write_json(check_path(path), record)
    return record


def icvf_encoder_path(task: Task, steps: int, dataset_size: int, config: ICVFConfig) -> Path:
    """Where `auto` looks: one cached at exactly this budget (the user trained it), else the
    bundled one (`lwail/bundled/encoders/<task>-icvf.pt`) if it was trained at this budget, else
    the cache entry, to be trained."""
    cached = icvf_cache_path(task, steps, dataset_size, config)
    bundled = BUNDLED_ENCODERS / f"{task.name}-icvf.pt"
    if cached.is_file() or not bundled.is_file():
        return cached
    made = encoder_metadata(bundled)
    at_budget = made.get("steps") == steps and made.get("dataset") == random_dataset_id(
        task, dataset_size
    )
    return bundled if at_budget else cached


def train_task_encoder(
    task: Task,
    steps: int,
    dataset_size: int,
    config: ICVFConfig,
    path: Path,
    device: str = "cpu",
    seed: int = 0,
    progress: bool = True,
    checkpoint_every: int = CHECKPOINT_EVERY,
) -> Phi:
    """Train ICVF on the task's random dataset (made if missing), save phi at `path`.

    One process writes `path` at a time (a lock beside it). The training state is checkpointed
    beside it (`checkpoint_path`) and the same call resumes from it; it is removed once phi is
    saved. Every 10k steps the log gains the encoder check's numbers
    (`lwail.training.encoder_check`), so that a user sees when the embedding leaves its init."""
    from lwail.data.demonstrations import transitions
    from lwail.data.random import random_dataset
    from lwail.data.store import load_episodes
    from lwail.lock import FolderLock
    from lwail.training.encoder_check import ProbeStates, embedding_numbers, velocity_count

    lock = FolderLock(path.parent, name=f".{path.name}.lock")
    path.parent.mkdir(parents=True, exist_ok=True)
    lock.acquire()
    try:
        dataset_id = random_dataset(task, size=dataset_size, seed=seed)
        data = transitions(load_episodes(dataset_id, task))
        probe = ProbeStates.sample(data.observations, data.next_observations, velocity_count(task))
        checkpoint = checkpoint_path(path)
        model, log = train_icvf(
            data.observations,
            data.next_observations,
            data.trajectory_ends,
            steps,
            config,
            seed=seed,
            device=device,
            progress=progress,
            checkpoint=checkpoint,
            on_log=lambda step, phi: embedding_numbers(phi, probe),
            checkpoint_every=checkpoint_every,
        )
        save_encoder(
            model.phi().cpu(),
            path,
            {
                "task": task.name,
                "dataset": dataset_id,
                "steps": steps,
                "seed": seed,
                "wall_time_s": log[-1]["wall_time_s"] if log else 0.0,
                "final_loss": log[-1]["icvf/loss"] if log else None,
                "log": log,
            },
        )
        checkpoint.unlink(missing_ok=True)
    finally:
        lock.release()
    return load_encoder(path, task.obs_dim)


def checkpoint_path(encoder: Path) -> Path:
    """Where the training of `encoder` keeps its state: `<name>.checkpoint.pt` beside it."""
    return encoder.with_name(f"{encoder.stem}.checkpoint.pt")


ENCODERS = ("auto", "none", "pwdice", "curl")
"""Encoder names; anything else is a path to a saved phi."""


def encoder_for(config: EncoderConfig, task: Task) -> nn.Module:
    """The encoder a config names, on its device: frozen, except CURL's (trained online)."""
    device = getattr(config, "device", "cpu")
    name = config.encoder
    if name == "none":
        return Identity(task.obs_dim).to(device)
    if name == "curl":
        return CURLEncoder(task.obs_dim, config.curl).to(device)
    if name == "pwdice":
        phi: nn.Module = pwdice_encoder(task, config, device)
    elif name == "auto":
        steps, size = icvf_steps(config, task), config.random_dataset_size
        path = icvf_encoder_path(task, steps, size, config.icvf)
        if path.is_file():
            phi = load_encoder(path, task.obs_dim)
        elif steps <= AUTO_TRAIN_MAX_STEPS:
            print(f"no ICVF encoder for {task.name} yet: training one ({steps} steps)")
            phi = train_task_encoder(task, steps, size, config.icvf, path, device)
        else:
            raise UserError(
                f"no ICVF encoder for {task.name} at {steps} steps on {size} random transitions: "
                f"make it once with `lwail icvf train {task.name} --steps {steps}"
                f"{'' if size == D4RL_SIZE else f' --dataset-size {size}'}`, "
                "or pass --encoder PATH (e.g. the authors' released encoder)"
            )
    else:
        phi = load_encoder(name, task.obs_dim)
    return phi.to(device).requires_grad_(False)


def pwdice_encoder(task: Task, config: EncoderConfig, device: str) -> nn.Module:
    """PW-DICE's encoder for the task: cached, else pretrained now on its random dataset."""
    from lwail.data.demonstrations import transitions
    from lwail.data.random import random_dataset
    from lwail.data.store import load_episodes

    c = config.pwdice
    tag = f"pwdice-{c.epochs}ep-{config.random_dataset_size}random-{c.dim}d"
    path = cache_dir() / "encoders" / task.name / f"{tag}.pt"
    if path.is_file():
        return load_pwdice(path, task.obs_dim)
    print(f"no PW-DICE encoder for {task.name} yet: training one ({c.epochs} epochs)")
    dataset_id = random_dataset(task, size=config.random_dataset_size, seed=0)
    data = transitions(load_episodes(dataset_id, task))
    partial = path.with_name(f"{tag}.partial.pt")
    encoder, log = train_pwdice(
        data.observations, data.next_observations, c, device=device, checkpoint=partial
    )
    save_pwdice(
        encoder.cpu(),
        path,
        {"task": task.name, "dataset": dataset_id, "wall_time_s": log[-1]["wall_time_s"],
         "final": log[-1]},
    )  # fmt: skip
    partial.unlink()
    return load_pwdice(path, task.obs_dim)


def check_path(encoder: Path) -> Path:
    """Where an encoder's check is written: `<name>.check.json` beside it."""
    return encoder.with_name(f"{encoder.stem}.check.json")


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_encoder(path: Path, task: Task, dataset_size: int = D4RL_SIZE) -> dict[str, Any]:
    """Run the encoder check (`lwail.training.encoder_check`) of the phi at `path` on the task's
    random transitions (D4RL's 1M) and, where they are local, its expert episodes (the reward
    probe).
    Returns the record `lwail icvf check` writes beside the encoder; `recorded_check` reads it."""
    from lwail.data.demonstrations import transitions
    from lwail.data.store import load_episodes, local_dataset_ids
    from lwail.training.encoder_check import THRESHOLDS, check_numbers, verdict

    phi = load_encoder(path, task.obs_dim)
    random_id = random_dataset_id(task, dataset_size)
    local = local_dataset_ids()
    if random_id not in local:
        size = "" if dataset_size == D4RL_SIZE else f" --size {dataset_size}"
        raise UserError(
            f"the encoder check needs {random_id}: make it with "
            f"`lwail data random {task.name}{size}`"
        )
    expert_id = f"lwail/{task.name}/expert-v0"
    expert = transitions(load_episodes(expert_id, task)) if expert_id in local else None
    numbers = check_numbers(phi, task, transitions(load_episodes(random_id, task)), expert)
    passes, failed = verdict(numbers)
    return {
        "encoder": str(path),
        "encoder_sha256": file_digest(path),
        "task": task.name,
        "random_dataset": random_id,
        "expert_dataset": expert_id if expert is not None else None,
        "numbers": numbers,
        "thresholds": [t.describe() for t in THRESHOLDS],
        "passes": passes,
        "failed": failed,
    }


def recorded_check(path: Path, task: Task) -> dict[str, Any] | None:
    """The check written beside the encoder, if it was made of this very file for this task."""
    record_path = check_path(path)
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict):
        return None
    if record.get("encoder_sha256") != file_digest(path) or record.get("task") != task.name:
        return None
    return record
