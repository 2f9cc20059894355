"""The one small interface every method implements, and training one into a run folder.

A method is a typed config class (the paper's defaults), per-method overrides of it, and a
`train(config, run, progress)` function that fills a run folder (`lwail.runs.Run`). Each module
that defines methods lists them in its `METHODS`; `lwail.experiments.registry` gathers them by name.
"""

from __future__ import annotations

import contextlib
import gc
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from lwail.config import EncoderConfig, RunConfig, scaled, to_dict, validate, with_overrides
from lwail.errors import RunFailed, UserError, no_space
from lwail.io import check_writable_folder, write_text
from lwail.memory import check_run
from lwail.runs import Run, TrainingDiverged, default_run_dir

TrainFn = Callable[[Any, Run, bool], None]
RewardFn = Callable[[Any, Run], Any]
"""(config, run) -> the method's RewardSource for the off-policy loop (`lwail.rl.rewards`)."""


@dataclass(frozen=True)
class Method:
    name: str
    config_class: type[RunConfig]
    train: TrainFn
    description: str
    overrides: dict[str, Any] = field(default_factory=dict)
    """Config fields this method sets apart from the class defaults (e.g. encoder='none')."""
    reward: RewardFn | None = None
    """For methods that are TD3 on a reward source: builds it. Such a method can train several
    seeds in one process (`run_method_seeds`, `lwail train --seeds`)."""
    demonstrations: bool = True
    """Whether it learns from expert data; one that does not (TD3 on the true reward) refuses
    the options that choose it (`--expert-dataset`, `--trajectories`, `--subsample`)."""

    def config(self, scale: str = "paper", **fields: Any) -> Any:
        """The method's config at `scale`, then `fields` (dotted keys reach nested configs)."""
        config = with_overrides(self.config_class(), self.overrides)
        config = scaled(config, scale)
        return with_overrides(config, fields)


def recorded_config(config: RunConfig) -> dict[str, Any]:
    """The config as config.json records it: its fields; the expert data and its normalized
    score (`expert_dataset_id`, `expert_return`, `expert_score`: the run's ceiling); for a run on
    an ICVF phi, the file and how it was made (`encoder_path`, `encoder_steps`,
    `encoder_dataset`)."""
    from lwail.data.demonstrations import expert_provenance
    from lwail.tasks import get_task
    from lwail.training.encoders import encoder_provenance

    task = get_task(config.task)
    recorded = to_dict(config)
    # No expert data: TD3 on the true reward needs none; the others fail on loading it.
    with contextlib.suppress(UserError):
        recorded |= expert_provenance(config, task)
    if isinstance(config, EncoderConfig):
        recorded |= encoder_provenance(config, task)
    return recorded


def run_method(
    method: Method,
    config: RunConfig,
    out: Path | None = None,
    force: bool = False,
    progress: bool = True,
    labels: dict[str, Any] | None = None,
    keep_checkpoint: bool = False,
) -> Path:
    """Train `method` with `config` into `out`; a divergence or crash marks the run failed
    (with the reason in status.json) and re-raises, a divergence or a full disk as a one-line
    RunFailed (`stop`) with the traceback in the run's error.log. A folder holding an unfinished
    run of the same config resumes from its checkpoint, if the method checkpoints
    (`lwail.runs.Run`)."""
    validate(config)
    out = out or default_run_dir(config.scale, method.name, config.task, config.seed)
    check_writable_folder(out, "run folder")
    run = Run(
        Path(out),
        method.name,
        recorded_config(config),
        force=force,
        labels=labels,
        keep_checkpoint=keep_checkpoint,
    )
    torch.manual_seed(config.seed)  # network inits draw from here, in construction order
    try:
        with unchecked_distributions():
            method.train(config, run, progress)
    except KeyboardInterrupt:
        run.fail("interrupted")
        raise
    except UserError:
        raise  # bad input found during set-up: nothing was written
    except Exception as exc:
        reason = stop_reason(exc)
        if reason is not None:
            raise stop([run], exc, reason) from exc
        run.fail(f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}")
        raise
    finally:
        run.release()
    return Path(out)


def run_method_seeds(
    method: Method,
    configs: list[Any],
    outs: list[Path] | None = None,
    force: bool = False,
    progress: bool = True,
) -> list[Path]:
    """Train the seeds of `configs` (alike but for the seed) in one process, with their TD3
    updates stacked (`lwail.training.loop.train_off_policy_seeds`), each into its own run folder. A
    divergence or crash marks every seed's run failed (they share the process) and re-raises."""
    from lwail.training.loop import train_off_policy_seeds

    if method.reward is None:
        raise UserError(
            f"{method.name} cannot train several seeds in one process; only TD3 on a reward "
            "source can (`lwail methods` marks them '--seeds'); pass one --seed, or use "
            "`lwail suite run`"
        )
    for config in configs:
        validate(config)
    check_run(configs[0], seeds=len(configs))  # the seeds share this process's memory
    outs = outs or [default_run_dir(c.scale, method.name, c.task, c.seed) for c in configs]
    for out in outs:
        check_writable_folder(out, "run folder")
    runs = [
        Run(Path(out), method.name, recorded_config(config), force=force)
        for out, config in zip(outs, configs, strict=True)
    ]
    try:
        rewards = []
        for config, run in zip(configs, runs, strict=True):
            torch.manual_seed(config.seed)  # as run_method: the reward's nets draw from here
            rewards.append(method.reward(config, run))
        train_off_policy_seeds(configs, rewards, runs, progress)
    except UserError:
        raise
    except BaseException as exc:
        stopped = stop_reason(exc)
        if stopped is not None:
            raise stop(runs, exc, f"batched seeds: {stopped}") from exc
        reason = (
            "interrupted" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}"
        )
        for run in runs:
            run.fail(f"batched seeds: {reason}")
        raise
    finally:
        for run in runs:
            run.release()
    return [Path(o) for o in outs]


ERROR_LOG = "error.log"
"""The traceback of a run stopped by a divergence or a full disk, in its folder; the console
gets one line."""


def stop_reason(exc: BaseException) -> str | None:
    """The one line of a run stopped by a divergence or a full disk, None for other failures
    (a bug, whose traceback stays on the console)."""
    if isinstance(exc, TrainingDiverged):
        return f"run diverged {exc}"
    full = no_space(exc)
    return None if full is None else f"run failed: {full}"


def stop(runs: Sequence[Run], exc: BaseException, reason: str) -> RunFailed:
    """Mark the runs failed with `reason` and write `exc`'s traceback to their error.log, as far
    as the disk lets them be written; returns the one line to raise, naming the first log."""
    text = "".join(traceback.format_exception(exc))
    release_frames(exc)
    if not runs[0].started:
        return RunFailed(f"{reason}; before the run started: nothing written to {runs[0].out}")
    try:
        for run in runs:
            write_text(run.out / ERROR_LOG, text)
        logged = f"log at {runs[0].out / ERROR_LOG}"
    except OSError:
        logged = "the log could not be written"
    try:
        for run in runs:
            run.fail(reason)
        status = "status failed"
    except OSError:
        status = "status.json could not be written"
    return RunFailed(f"{reason}; {status}; {logged}")


def release_frames(exc: BaseException | None) -> None:
    """Free the locals of the frames `exc` (and what it was raised in handling of) left: a
    half-written file still open in one keeps its space taken on a full disk."""
    while exc is not None:
        traceback.clear_frames(exc.__traceback__)
        exc = exc.__context__
    gc.collect()


@contextlib.contextmanager
def unchecked_distributions() -> Iterator[None]:
    """torch.distributions without their argument checks for the block: a diverged policy's NaN
    then reaches the losses the run checks (`lwail.runs.check_finite`) instead of raising a
    ValueError that prints the tensors (SB3's and imitation's policies, IQ-Learn's actor)."""
    before = torch.distributions.Distribution._validate_args  # no public getter
    torch.distributions.Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        torch.distributions.Distribution.set_default_validate_args(before)
