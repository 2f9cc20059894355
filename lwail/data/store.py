"""Episodes to and from Minari datasets on disk, validated against the task they are used with.

A dataset is Minari's own folder `<root>/<namespace>/<name>-vN/data/{main_data.hdf5,
metadata.json}`, so `minari show/list` and `minari.load_dataset` read what we write. Our own
facts about a dataset (how it was made, policy, seed, returns) sit in metadata.json under the
key "lwail", beside Minari's fields (`algorithm_name`, `description`, `ref_min_score`, ...),
with the SHA-256 of each data file (`checksums`), which every load checks (`verify_dataset`):
a dataset whose values changed since it was made is refused.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import logging
import os
import platform
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import minari
import numpy as np
from minari.data_collector import EpisodeBuffer
from minari.dataset.minari_dataset import parse_dataset_id
from minari.namespace import create_namespace, list_local_namespaces

from lwail import __version__
from lwail.errors import UserError, first_line
from lwail.paths import cache_dir
from lwail.tasks import Task

METADATA_KEY = "lwail"
LOCAL_NAMESPACE = "lwail"
METADATA_FILE = "metadata.json"
"""Minari's metadata file in a dataset's data folder, the one data file not checksummed (the
checksums are in it)."""
STAGING = ".staging"
"""Prefix of the hidden folders datasets are built in: `.staging-<host>-<pid>-<random>`."""


@dataclass(frozen=True)
class Episode:
    """One trajectory of T steps, dtypes as the env gives them and as Minari stores them."""

    observations: np.ndarray
    """(T + 1, obs_dim) float64: the reset state, then the state after each step."""
    actions: np.ndarray
    """(T, act_dim) float32."""
    rewards: np.ndarray
    """(T,) float64."""
    terminations: np.ndarray
    """(T,) bool: the env reached a terminal state (no bootstrapping past it)."""
    truncations: np.ndarray
    """(T,) bool: the episode was cut (time limit, end of the data) in a non-terminal state."""

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def episode_return(self) -> float:
        return float(np.sum(self.rewards))


def make_episode(
    observations: Any, actions: Any, rewards: Any, terminations: Any, truncations: Any
) -> Episode:
    """An Episode with the canonical dtypes (shapes are checked by `validate`)."""
    return Episode(
        observations=np.asarray(observations, dtype=np.float64),
        actions=np.asarray(actions, dtype=np.float32),
        rewards=np.asarray(rewards, dtype=np.float64),
        terminations=np.asarray(terminations, dtype=bool),
        truncations=np.asarray(truncations, dtype=bool),
    )


def validate(episodes: Sequence[Episode], task: Task, source: str) -> None:
    """Raise a one-line UserError naming `source` if the episodes cannot serve `task`."""
    if not episodes:
        raise UserError(f"{source}: no episodes")
    for i, ep in enumerate(episodes):
        where = f"{source}: episode {i}"
        steps = len(ep.actions)
        if steps == 0:
            raise UserError(f"{where} is an empty trajectory (0 steps)")
        if ep.observations.ndim != 2 or ep.observations.shape[1] != task.obs_dim:
            raise UserError(
                f"{where}: observations have shape {ep.observations.shape}, "
                f"task {task.name} has {task.obs_dim}-dim observations"
            )
        if ep.actions.ndim != 2 or ep.actions.shape[1] != task.act_dim:
            raise UserError(
                f"{where}: actions have shape {ep.actions.shape}, "
                f"task {task.name} has {task.act_dim}-dim actions"
            )
        if len(ep.observations) != steps + 1:
            raise UserError(f"{where}: {len(ep.observations)} observations for {steps} actions")
        for name in ("rewards", "terminations", "truncations"):
            if getattr(ep, name).shape != (steps,):
                raise UserError(
                    f"{where}: {name} have shape {getattr(ep, name).shape}, expected ({steps},)"
                )
        for name in ("observations", "actions", "rewards"):
            bad = ~np.isfinite(getattr(ep, name))
            if bad.any():
                raise UserError(f"{where}: {int(bad.sum())} NaN/inf values in {name}")


def datasets_root() -> Path:
    """`$MINARI_DATASETS_PATH`, else `<cache>/minari`, as an absolute path; exported so
    Minari's tools agree (Minari joins a relative root into its own paths twice)."""
    root = Path(os.environ.get("MINARI_DATASETS_PATH") or cache_dir() / "minari").absolute()
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    return root


def _check_id(dataset_id: str) -> None:
    try:
        parse_dataset_id(dataset_id)
    except ValueError:
        raise UserError(
            f"malformed dataset id {dataset_id!r}; use namespace/name-vN, "
            "e.g. lwail/hopper/expert-v0"
        ) from None


@contextlib.contextmanager
def _minari_root(root: Path) -> Iterator[None]:
    """Point Minari at another root for the block (it reads the variable on every call)."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def save_dataset(
    dataset_id: str,
    episodes: Sequence[Episode],
    task: Task,
    metadata: dict[str, Any],
    *,
    algorithm_name: str,
    description: str,
    overwrite: bool = False,
) -> Path:
    """Write `episodes` as the Minari dataset `dataset_id`; returns its folder.

    The dataset is built under a hidden staging folder of the root (Minari skips hidden
    folders) and renamed into place only when complete, so an interrupted or failed write leaves
    nothing that loads. `metadata` (JSON-able) is stored under metadata.json's "lwail" key, with
    the task name and lwail's version added; the task's D4RL reference scores go into Minari's
    `ref_min_score`/`ref_max_score`.
    """
    _check_id(dataset_id)
    validate(episodes, task, f"dataset {dataset_id}")
    root = datasets_root()
    final = root / dataset_id
    if final.exists() and not overwrite:
        raise UserError(
            f"dataset {dataset_id} already exists at {final}; choose another id "
            "or overwrite it (--overwrite)"
        )
    root.mkdir(parents=True, exist_ok=True)
    clear_stale_staging(root)
    check_space(episodes, root, dataset_id)

    env = task.make_env()
    spec = env.unwrapped.spec  # the registered env and its kwargs, without our wrappers
    buffers = [
        EpisodeBuffer(
            id=i,
            observations=ep.observations,
            actions=ep.actions,
            rewards=ep.rewards,
            terminations=ep.terminations,
            truncations=ep.truncations,
        )
        for i, ep in enumerate(episodes)
    ]
    prefix = f"{STAGING}-{platform.node()}-{os.getpid()}-"
    staging = Path(tempfile.mkdtemp(prefix=prefix, dir=root))
    try:
        with _minari_root(staging), warnings.catch_warnings():
            # Minari warns about every optional field we leave out (code_permalink, email, ...).
            warnings.simplefilter("ignore", UserWarning)
            dataset = minari.create_dataset_from_buffers(
                dataset_id,
                buffers,
                env=spec,
                observation_space=env.observation_space,
                action_space=env.action_space,
                algorithm_name=algorithm_name,
                author="lwail",
                description=description,
                ref_min_score=task.ref_min_score,
                ref_max_score=task.ref_max_score,
            )
            lwail_meta = {
                "task": task.name,
                "lwail_version": __version__,
                **metadata,
                "checksums": checksums(dataset.storage.data_path),
            }
            dataset.storage.update_metadata({METADATA_KEY: lwail_meta})
        _ensure_namespace(dataset_id)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            os.rename(final, staging / "replaced")
        os.rename(staging / dataset_id, final)
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        raise UserError(
            f"no space left on device under {root}: dataset {dataset_id} not saved"
        ) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        env.close()
    return final


def clear_stale_staging(root: Path) -> None:
    """Delete the staging folders of this host's writers that are gone: a crash (h5py has
    crashed on a full disk) leaves its folder, which no finally clause can remove."""
    for folder in root.glob(f"{STAGING}-{platform.node()}-*"):
        pid = folder.name.removeprefix(f"{STAGING}-{platform.node()}-").split("-")[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        pass
    return True


def check_space(episodes: Sequence[Episode], root: Path, dataset_id: str) -> None:
    """Refuse to write a dataset the disk has no room for: h5py writing onto a full disk can
    crash the process rather than raise."""
    arrays = sum(
        ep.observations.nbytes + ep.actions.nbytes + ep.rewards.nbytes + 2 * len(ep)
        for ep in episodes
    )
    needed = int(arrays * 1.1) + 32 * 1024 * len(episodes) + (1 << 20)  # HDF5 measured: 22 KiB
    free = shutil.disk_usage(root).free
    if needed > free:
        raise UserError(
            f"dataset {dataset_id} needs about {needed / 2**20:.1f} MiB, {root} has "
            f"{free / 2**20:.1f} MiB free; free some space first"
        )


def checksums(data_path: Path) -> dict[str, str]:
    """SHA-256 of each file of a dataset's data folder but its metadata, by name."""
    digests = {}
    for path in sorted(data_path.iterdir()):
        if path.is_file() and path.name != METADATA_FILE:
            with path.open("rb") as f:
                digests[path.name] = hashlib.file_digest(f, "sha256").hexdigest()
    return digests


def verify_dataset(dataset: minari.MinariDataset, dataset_id: str) -> bool:
    """Check a dataset's data files against the checksums written when it was made: True if
    they match, False if it has none (made before lwail wrote them, or not by lwail); a
    mismatch is a UserError naming the file."""
    ours = dataset.storage.metadata.get(METADATA_KEY, {})
    recorded = ours.get("checksums") if isinstance(ours, dict) else "none"
    if not isinstance(recorded, dict | None):
        raise UserError(
            f"dataset {dataset_id}: its {METADATA_KEY!r} metadata is not what lwail writes "
            "(corrupted or changed since it was made); make the dataset again"
        )
    if recorded is None:
        return False
    found = checksums(dataset.storage.data_path)
    for name in sorted(set(recorded) | set(found)):
        if recorded.get(name) != found.get(name):
            what = "is missing" if name not in found else "does not match its checksum"
            raise UserError(
                f"dataset {dataset_id}: {name} {what} (corrupted or changed since it was "
                "made); make the dataset again"
            )
    return True


def verify_local(dataset_id: str) -> bool:
    """`verify_dataset` of a local dataset by its id (`lwail data verify`)."""
    datasets_root()
    try:
        dataset = minari.load_dataset(dataset_id)
    except Exception as exc:  # a broken folder: h5py, json and Minari raise many kinds
        raise UserError(f"dataset {dataset_id} cannot be read: {first_line(exc)}") from None
    return verify_dataset(dataset, dataset_id)


def _ensure_namespace(dataset_id: str) -> None:
    """Register the dataset's namespace in the real root, as Minari does on creation."""
    namespace = parse_dataset_id(dataset_id)[0]
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)


def local_dataset_ids() -> list[str]:
    """Ids of the datasets under `datasets_root()`, sorted."""
    if not datasets_root().is_dir():  # none; and Minari's listing would make the folder
        return []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a misconfigured folder is skipped, not an error here
        return sorted(minari.list_local_datasets())


def dataset_folders() -> list[str]:
    """Ids of every dataset folder (one holding `data/`) under `datasets_root()`, sorted, those
    whose metadata Minari cannot read included: `local_dataset_ids` skips them, a check must
    not."""
    root = datasets_root()
    found = []

    def visit(folder: Path) -> None:
        for child in folder.iterdir():
            if not child.is_dir() or child.name.startswith("."):  # staging folders are hidden
                continue
            if (child / "data").is_dir():
                found.append(child.relative_to(root).as_posix())
            else:
                visit(child)

    if root.is_dir():
        visit(root)
    return sorted(found)


def dataset_metadata(dataset_id: str) -> dict[str, Any]:
    """Minari's metadata of a local dataset (our facts under the "lwail" key)."""
    datasets_root()
    return dict(minari.load_dataset(dataset_id).storage.metadata)


class _FailedRequests(logging.Handler):
    """Takes huggingface_hub's warnings (each failed request and its retry) off the console and
    keeps what they say was tried, for the one line a failed download ends in."""

    MARK = " thrown while requesting "

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.count = 0
        self.last = ""

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if self.MARK in message:
            self.count += 1
            self.last = message.partition(self.MARK)[2]

    def tried(self) -> str:
        """E.g. '; tried GET https://huggingface.co/api/datasets 6 times', or '' if nothing was."""
        return f"; tried {self.last} {self.count} times" if self.count else ""


@contextlib.contextmanager
def _quiet_hub() -> Iterator[_FailedRequests]:
    """huggingface_hub's log, for the block, into a `_FailedRequests` only."""
    # imported first: importing it (lazily, from inside a download) sets up the logger anew
    import huggingface_hub.utils.logging  # noqa: F401

    logger = logging.getLogger("huggingface_hub")
    saved = logger.level, logger.propagate, logger.handlers[:]
    failed = _FailedRequests()
    logger.setLevel(logging.WARNING)
    logger.propagate, logger.handlers = False, [failed]
    try:
        yield failed
    finally:
        logger.setLevel(saved[0])
        logger.propagate, logger.handlers = saved[1], saved[2]


def download(dataset_id: str) -> None:
    """Fetch a Minari remote dataset (`mujoco/...`, `D4RL/...`) into the data home: the one
    place that reaches the network (`lwail data download`), so a run never waits on it."""
    datasets_root()
    if dataset_id.startswith(f"{LOCAL_NAMESPACE}/"):
        raise UserError(f"{dataset_id} is a local id ({LOCAL_NAMESPACE}/...): nothing to download")
    with _quiet_hub() as failed:
        try:
            minari.download_dataset(dataset_id)
        except Exception as e:  # offline, an unknown remote id, ...
            raise UserError(
                f"dataset {dataset_id} could not be downloaded ({e}){failed.tried()}"
            ) from None


def _open(dataset_id: str, task: Task) -> minari.MinariDataset:
    # only a folder that is there is loaded: Minari's load makes its root, even for none
    if (datasets_root() / dataset_id).is_dir():
        try:
            return minari.load_dataset(dataset_id)
        except FileNotFoundError:
            pass
        except Exception as e:  # a broken folder: h5py, json and Minari raise many kinds
            raise UserError(f"dataset {dataset_id} cannot be read: {e}") from None
    if not dataset_id.startswith(f"{LOCAL_NAMESPACE}/"):
        raise UserError(
            f"dataset {dataset_id} is not local: fetch it with `lwail data download {dataset_id}` "
            f"(needs the network), or author one: lwail data expert {task.name} --policy PATH"
        )
    local = ", ".join(local_dataset_ids()) or "none"
    raise UserError(
        f"unknown dataset {dataset_id}; local datasets: {local} "
        f"(make one with `lwail data random {task.name}` or "
        f"`lwail data expert {task.name} --policy PATH`)"
    )


def _flat(observations: Any, dataset_id: str) -> np.ndarray:
    # Minari's D4RL/pointmaze datasets keep PointMaze's dict observation; its "observation"
    # entry is the (x, y, vx, vy) state that our maze2d tasks observe.
    if isinstance(observations, dict):
        if "observation" not in observations:
            raise UserError(
                f"dataset {dataset_id}: dict observations without an 'observation' "
                f"entry (keys: {', '.join(observations)})"
            )
        observations = observations["observation"]
    return np.asarray(observations)


def load_episodes(dataset_id: str, task: Task) -> list[Episode]:
    """All episodes of `dataset_id`, checked against the checksums written when it was made
    (`verify_dataset`) and validated against `task` (sizes, finite values, lengths).

    A missing dataset is never fetched here: a UserError says how to download (`download`) or
    make one.
    """
    dataset = _open(dataset_id, task)
    verify_dataset(dataset, dataset_id)  # a file changed since it was made is refused
    storage = dataset.storage
    episodes = []
    try:
        for raw in storage.get_episodes(dataset.episode_indices):
            episodes.append(
                make_episode(
                    _flat(raw["observations"], dataset_id),
                    raw["actions"],
                    raw["rewards"],
                    raw["terminations"],
                    raw["truncations"],
                )
            )
    except UserError:
        raise
    except KeyError as e:
        raise UserError(
            f"dataset {dataset_id}: missing key in episode {len(episodes)} ({e})"
        ) from None
    except Exception as e:
        raise UserError(
            f"dataset {dataset_id}: episode {len(episodes)} cannot be read: {e}"
        ) from None
    validate(episodes, task, f"dataset {dataset_id}")
    return episodes
