"""The data layer: Minari round trips, random and expert data, imports, demonstrations, CLI."""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import minari
import numpy as np
import pytest
from helpers import d4rl_arrays

from lwail.data import store
from lwail.data.data_cli import register
from lwail.data.demonstrations import (
    make_demonstrations,
    select_trajectories,
    subsample,
    transitions,
)
from lwail.data.experts import record_expert
from lwail.data.importers import import_file
from lwail.data.policies import load_policy
from lwail.data.random import collect_random, random_dataset
from lwail.data.store import Episode, load_episodes, make_episode, save_dataset
from lwail.errors import UserError
from lwail.rl.td3 import Actor, save_actor
from lwail.tasks import get_task

HOPPER = get_task("hopper")
SHARED_TQC = Path(__file__).resolve().parents[2] / "shared/data/experts/tqc-Hopper-v3.zip"


@pytest.fixture(autouse=True)
def root(tmp_path, monkeypatch) -> Path:
    """A fresh, empty Minari root per test."""
    path = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(path))
    return path


@pytest.fixture(scope="module")
def random_episodes() -> list[Episode]:
    return collect_random(HOPPER, 300, seed=0)


def fake_episode(steps: int, episode_return: float, obs_dim: int = 11, act_dim: int = 3) -> Episode:
    last = np.arange(steps) == steps - 1
    return make_episode(
        np.zeros((steps + 1, obs_dim)),
        np.zeros((steps, act_dim)),
        np.full(steps, episode_return / max(steps, 1)),
        np.zeros(steps, bool),
        last,
    )


def save(dataset_id: str, episodes, **kw) -> Path:
    return save_dataset(
        dataset_id,
        episodes,
        HOPPER,
        {"kind": "test"},
        algorithm_name="test",
        description="test data",
        **kw,
    )


# --- random data and the Minari round trip -------------------------------------------------


def test_random_episodes_follow_the_d4rl_recipe(random_episodes):
    assert sum(len(ep) for ep in random_episodes) == 300
    for ep in random_episodes[:-1]:
        assert ep.terminations[-1] != ep.truncations[-1]  # ends on a fall or the time limit
        assert not ep.terminations[:-1].any() and not ep.truncations[:-1].any()
    assert random_episodes[-1].truncations[-1]  # cut at the requested size
    again = collect_random(HOPPER, 300, seed=0)
    assert all(
        np.array_equal(a.observations, b.observations)
        for a, b in zip(random_episodes, again, strict=True)
    )


def test_minari_round_trip(random_episodes, root):
    path = save("lwail/hopper/rt-v0", random_episodes)
    assert path == root / "lwail/hopper/rt-v0"
    assert (path / "data" / "main_data.hdf5").is_file()
    loaded = load_episodes("lwail/hopper/rt-v0", HOPPER)
    assert len(loaded) == len(random_episodes)
    for a, b in zip(random_episodes, loaded, strict=True):
        for field in ("observations", "actions", "rewards", "terminations", "truncations"):
            assert np.array_equal(getattr(a, field), getattr(b, field))
        assert b.observations.dtype == np.float64 and b.actions.dtype == np.float32

    dataset = minari.load_dataset("lwail/hopper/rt-v0")  # Minari's own reader agrees
    assert dataset.total_episodes == len(random_episodes)
    assert dataset.total_steps == 300
    meta = dataset.storage.metadata
    assert meta["ref_min_score"] == HOPPER.ref_min_score
    assert meta["ref_max_score"] == HOPPER.ref_max_score
    assert meta["lwail"]["task"] == "hopper" and meta["lwail"]["kind"] == "test"
    assert "lwail/hopper/rt-v0" in minari.list_local_datasets()
    assert dataset.recover_environment().spec.id == "Hopper-v5"


def test_random_dataset_is_cached_by_size_and_seed(monkeypatch):
    dataset_id = random_dataset(HOPPER, 200, seed=1)
    assert dataset_id == "lwail/hopper/random-n200-s1-v0"
    made = store.dataset_metadata(dataset_id)["lwail"]
    assert (made["kind"], made["size"], made["seed"]) == ("random", 200, 1)

    def fail(*args, **kwargs):
        raise AssertionError("regenerated a cached dataset")

    monkeypatch.setattr("lwail.data.random.collect_random", fail)
    assert random_dataset(HOPPER, 200, seed=1) == dataset_id
    with pytest.raises(AssertionError):
        random_dataset(HOPPER, 200, seed=2)
    save("lwail/hopper/random-n300-s0-v0", [fake_episode(5, 1.0)])  # other data under the id
    with pytest.raises(UserError, match=r"exists but is not 300 random steps.*holds: test"):
        random_dataset(HOPPER, 300, seed=0)


# --- atomic writes and overwriting ---------------------------------------------------------


def test_a_failing_write_leaves_no_dataset(random_episodes, root, monkeypatch):
    real = minari.create_dataset_from_buffers

    def write_half_then_fail(dataset_id, buffers, **kwargs):
        real(dataset_id, buffers[: len(buffers) // 2], **kwargs)
        raise RuntimeError("disk full")

    monkeypatch.setattr(store.minari, "create_dataset_from_buffers", write_half_then_fail)
    with pytest.raises(RuntimeError, match="disk full"):
        save("lwail/hopper/broken-v0", random_episodes)
    assert not (root / "lwail/hopper/broken-v0").exists()
    assert not list(root.glob(".staging-*"))
    assert minari.list_local_datasets() == {}
    with pytest.raises(UserError, match="unknown dataset lwail/hopper/broken-v0"):
        load_episodes("lwail/hopper/broken-v0", HOPPER)


def test_existing_dataset_is_kept_unless_overwrite(random_episodes):
    save("lwail/hopper/x-v0", random_episodes)
    with pytest.raises(UserError, match="already exists"):
        save("lwail/hopper/x-v0", random_episodes[:2])
    save("lwail/hopper/x-v0", random_episodes[:2], overwrite=True)
    assert len(load_episodes("lwail/hopper/x-v0", HOPPER)) == 2


# --- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda ep: [fake_episode(5, 1.0, obs_dim=12)], r"shape \(6, 12\).*11-dim"),
        (lambda ep: [fake_episode(5, 1.0, act_dim=2)], r"shape \(5, 2\).*3-dim actions"),
        (lambda ep: [fake_episode(0, 0.0)], "empty trajectory"),
        (lambda ep: [], "no episodes"),
        (
            lambda ep: [make_episode(np.full((6, 11), np.nan), *_rest(fake_episode(5, 1.0)))],
            "NaN/inf values in observations",
        ),
    ],
)
def test_bad_episodes_are_refused_with_the_reason(change, message, random_episodes):
    with pytest.raises(UserError, match=message):
        save("lwail/hopper/bad-v0", change(random_episodes))


def _rest(ep: Episode) -> tuple:
    return ep.actions, ep.rewards, ep.terminations, ep.truncations


def test_loading_for_the_wrong_task_names_both_sizes(random_episodes):
    save("lwail/hopper/x-v0", random_episodes)
    with pytest.raises(UserError, match=r"shape \(\d+, 11\), task walker2d has 17-dim"):
        load_episodes("lwail/hopper/x-v0", get_task("walker2d"))


def test_a_dataset_missing_a_key_is_refused(random_episodes, root):
    path = save("lwail/hopper/x-v0", random_episodes)
    with h5py.File(path / "data" / "main_data.hdf5", "a") as f:
        del f["episode_0/actions"]
    with pytest.raises(UserError, match="does not match its checksum"):
        load_episodes("lwail/hopper/x-v0", HOPPER)
    # a dataset without checksums (made elsewhere) is refused when it is read
    storage = minari.load_dataset("lwail/hopper/x-v0").storage
    lwail_meta = {k: v for k, v in storage.metadata["lwail"].items() if k != "checksums"}
    storage.update_metadata({"lwail": lwail_meta})
    with pytest.raises(UserError, match=r"missing key.*actions"):
        load_episodes("lwail/hopper/x-v0", HOPPER)


def test_unknown_ids_say_what_exists_and_how_to_make_data(random_episodes, monkeypatch):
    save("lwail/hopper/x-v0", random_episodes)
    with pytest.raises(UserError, match=r"unknown dataset lwail/hopper/nope-v0.*lwail/hopper/x-v0"):
        load_episodes("lwail/hopper/nope-v0", HOPPER)

    def offline(dataset_id):
        raise ConnectionError("no network")

    monkeypatch.setattr(store.minari, "download_dataset", offline)
    # A run never downloads: it names the command that does, and how to author one instead.
    with pytest.raises(UserError, match=r"lwail data download.*lwail data expert hopper --policy"):
        load_episodes("mujoco/hopper/expert-v0", HOPPER)
    with pytest.raises(UserError, match=r"could not be downloaded \(no network\)"):
        store.download("mujoco/hopper/expert-v0")
    with pytest.raises(UserError, match="malformed dataset id"):
        save("not an id!", random_episodes)


# --- imports -------------------------------------------------------------------------------


def test_import_npz_and_hdf5_split_into_the_same_episodes(random_episodes, tmp_path):
    arrays = d4rl_arrays(random_episodes)
    np.savez(tmp_path / "hop.npz", **arrays)
    with h5py.File(tmp_path / "hop.hdf5", "w") as f:
        for key, value in arrays.items():
            f[key] = value
        f["metadata/extra"] = 1  # D4RL files carry more; it is ignored
    for name in ("hop.npz", "hop.hdf5"):
        dataset_id, _ = import_file(HOPPER, tmp_path / name, f"lwail/hopper/{name[4:]}-v0")
        loaded = load_episodes(dataset_id, HOPPER)
        assert [len(ep) for ep in loaded] == [len(ep) for ep in random_episodes]
        assert all(
            np.array_equal(a.terminations, b.terminations)
            for a, b in zip(loaded, random_episodes, strict=True)
        )


def test_import_splits_where_the_next_state_jumps(random_episodes, tmp_path):
    arrays = d4rl_arrays(random_episodes)
    del arrays["timeouts"]  # older D4RL files: resets show only as discontinuities
    np.savez(tmp_path / "old.npz", **arrays)
    _, episodes = import_file(HOPPER, tmp_path / "old.npz")
    assert [len(ep) for ep in episodes] == [len(ep) for ep in random_episodes]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a: [a.pop(k) for k in ("actions", "terminals")], "lacks actions, terminals"),
        (lambda a: a.update(observations=a["observations"][:, :5]), r"\(300, 5\).*\(N, 11\)"),
        (lambda a: a["rewards"].__setitem__(3, np.inf), "NaN/inf values in rewards"),
        (lambda a: a.update({k: v[:0] for k, v in a.items()}), "empty trajectory"),
        (lambda a: a.update(rewards=a["rewards"][:-1]), "rewards has 299 rows"),
    ],
)
def test_bad_import_files_are_refused(change, message, random_episodes, tmp_path):
    arrays = d4rl_arrays(random_episodes)
    change(arrays)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(UserError, match=message):
        import_file(HOPPER, tmp_path / "bad.npz")


# --- demonstrations ------------------------------------------------------------------------


def test_one_trajectory_is_the_best_of_the_first_ten():
    returns = [5, 3, 9, 1, 2, 8, 0, 4, 6, 7, 100, 50]
    episodes = [fake_episode(10, r) for r in returns]
    (best,) = select_trajectories(episodes, 1)
    assert best is episodes[2]
    assert select_trajectories(episodes, 5) == episodes[:5]
    assert select_trajectories(episodes, "all") == select_trajectories(episodes, None) == episodes
    with pytest.raises(UserError, match="13 trajectories requested, the dataset has 12"):
        select_trajectories(episodes, 13)


def test_table6_takes_the_best_of_a_pool_as_the_release_does():
    returns = [float(r) for r in range(60)][::-1]  # the first episodes are the best
    episodes = [fake_episode(100, r) for r in returns[10:] + returns[:10]]  # best 10 at 50-59
    assert select_trajectories(episodes, 10, pool=50) == episodes[:10]  # of the first 50 only
    assert select_trajectories(episodes, 10, pool=60) == episodes[50:]
    demos = make_demonstrations(episodes, 10, 10, seed=0, pool=50)
    assert demos.num_pairs == 10 * 10  # 10 trajectories of 100 steps, one pair in every 10
    with pytest.raises(UserError, match="trajectory_pool 61 must be between"):
        select_trajectories(episodes, 10, pool=61)


def test_subsampling_keeps_one_pair_in_factor():
    rng = np.random.default_rng(0)
    ep = fake_episode(1000, 1.0)
    assert np.array_equal(subsample(ep, 1, rng), np.arange(1000))
    offsets = set()
    for _ in range(30):
        kept = subsample(ep, 10, rng)
        assert len(kept) == 100 and np.all(np.diff(kept) == 10)
        offsets.add(int(kept[0]))
    assert len(offsets) > 1 and offsets <= set(range(10))
    with pytest.raises(UserError):
        subsample(ep, 0, rng)


def test_demonstrations_hold_matching_pairs(random_episodes):
    demos = make_demonstrations(random_episodes, "all", 1, seed=0)
    assert demos.num_pairs == 300
    data = transitions(random_episodes)
    assert np.array_equal(demos.next_observations, data.next_observations)
    assert demos.observations.dtype == np.float32 and demos.actions.shape == (300, 3)
    assert make_demonstrations(random_episodes, 2, 3, seed=0).num_pairs in range(
        sum(len(ep) for ep in random_episodes[:2]) // 3 - 1,
        sum(len(ep) for ep in random_episodes[:2]) // 3 + 3,
    )
    ends = np.flatnonzero(data.trajectory_ends)
    assert np.array_equal(ends + 1, np.cumsum([len(ep) for ep in random_episodes]))
    assert np.array_equal(data.terminals[ends], [ep.terminations[-1] for ep in random_episodes])


# --- policies and expert data --------------------------------------------------------------


@pytest.fixture(scope="module")
def sb3_zip(tmp_path_factory) -> Path:
    from stable_baselines3 import SAC

    model = SAC(
        "MlpPolicy",
        HOPPER.make_env(),
        learning_starts=1,
        batch_size=8,
        seed=0,
        policy_kwargs={"net_arch": [16]},
        device="cpu",
    )
    model.learn(total_timesteps=2)  # one gradient step
    path = tmp_path_factory.mktemp("policy") / "sac-hopper.zip"
    model.save(path)
    return path


def test_load_policy_rolls_out_an_sb3_zip(sb3_zip):
    policy = load_policy(str(sb3_zip), HOPPER, deterministic=True)
    assert policy.algorithm.startswith("SAC")
    env = HOPPER.make_env()
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = policy(obs)
        assert action.shape == (3,) and np.all(np.abs(action) <= 1)
        assert np.array_equal(action, policy(obs))  # deterministic
        obs, *_ = env.step(action)


def test_record_expert_stores_its_facts(sb3_zip):
    dataset_id, returns = record_expert(HOPPER, str(sb3_zip), 2, False, 3, action_noise=0.1)
    assert dataset_id == "lwail/hopper/expert-v0" and len(returns) == 2
    made = store.dataset_metadata(dataset_id)["lwail"]
    assert made["policy"] == str(sb3_zip) and made["seed"] == 3 and made["deterministic"] is False
    assert made["mean_return"] == pytest.approx(np.mean(returns))
    assert made["normalized_score"] == pytest.approx(HOPPER.normalized_score(np.mean(returns)))
    loaded = load_episodes(dataset_id, HOPPER)
    assert [ep.episode_return for ep in loaded] == pytest.approx(returns)
    with pytest.raises(UserError, match="already exists"):
        record_expert(HOPPER, str(sb3_zip), 1, True, 0)


@pytest.mark.parametrize(
    ("spec", "task", "message"),
    [
        ("missing.zip", "hopper", "does not exist"),
        ("waypoint", "hopper", "maze2d tasks, not hopper"),
    ],
)
def test_bad_policies_are_refused(spec, task, message):
    with pytest.raises(UserError, match=message):
        load_policy(spec, get_task(task), True)


def test_corrupt_wrong_and_unknown_policy_files_are_refused(tmp_path, sb3_zip):
    (tmp_path / "actor.pt").write_bytes(b"")
    (tmp_path / "policy.pkl").write_bytes(b"")
    with pytest.raises(UserError, match="cannot read policy"):
        load_policy(str(tmp_path / "actor.pt"), HOPPER, True)
    save_actor(Actor(17, 6, 1.0, (8, 8)), tmp_path / "walker.pt", {"task": "walker2d"})
    with pytest.raises(UserError, match="hopper has 11 and 3"):
        load_policy(str(tmp_path / "walker.pt"), HOPPER, True)
    with pytest.raises(UserError, match="deterministic TD3 actor"):
        load_policy(str(tmp_path / "walker.pt"), get_task("walker2d"), False)
    with pytest.raises(UserError, match="unknown policy file type"):
        load_policy(str(tmp_path / "policy.pkl"), HOPPER, True)
    with pytest.raises(UserError, match="takes 11-dim observations, task walker2d has 17"):
        load_policy(str(sb3_zip), get_task("walker2d"), True)


def test_waypoint_expert_for_maze2d():
    task = get_task("maze2d-umaze")
    dataset_id, returns = record_expert(task, "waypoint", 2, True, 0)
    assert task.normalized_score(np.mean(returns)) > 90
    assert len(load_episodes(dataset_id, task)[0]) == task.max_episode_steps


@pytest.mark.skipif(not SHARED_TQC.is_file(), reason="needs ../shared/data/experts")
def test_shared_rl_zoo_hopper_expert_scores_as_an_expert():
    _, returns = record_expert(HOPPER, str(SHARED_TQC), 1, True, 0)
    assert returns[0] > 3000


# --- CLI -----------------------------------------------------------------------------------


def run_cli(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="lwail")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(list(argv))
    return args.func(args)


def test_cli_random_import_and_list(random_episodes, tmp_path, capsys):
    assert run_cli("data", "random", "hopper", "--size", "150", "--seed", "4") == 0
    np.savez(tmp_path / "hop file.npz", **d4rl_arrays(random_episodes))
    assert run_cli("data", "import", "hopper", str(tmp_path / "hop file.npz")) == 0
    capsys.readouterr()
    assert run_cli("data", "list") == 0
    out = capsys.readouterr().out
    assert "lwail/hopper/random-n150-s4-v0: " in out and "150 steps" in out
    assert f"lwail/hopper/hop-file-v0: {len(random_episodes)} episodes, 300 steps" in out
    with pytest.raises(SystemExit) as refused:  # argparse's choices: one line, exit 2
        run_cli("data", "random", "hoppa")
    assert refused.value.code == 2 and "invalid choice: 'hoppa'" in capsys.readouterr().err


def test_cli_expert_prints_each_return_and_the_mean(sb3_zip, capsys):
    argv = ["data", "expert", "hopper", "--policy", str(sb3_zip), "--episodes", "2"]
    assert run_cli(*argv, "--stochastic", "--id", "lwail/hopper/cli-v0") == 0
    out = capsys.readouterr().out
    assert "episode 0: return" in out and "episode 1: return" in out
    assert "mean return" in out and "normalized" in out and "lwail/hopper/cli-v0" in out
    assert store.dataset_metadata("lwail/hopper/cli-v0")["lwail"]["deterministic"] is False


def test_a_missing_remote_dataset_is_one_line_naming_the_download(tmp_path, capsys):
    from lwail.cli import main

    out = tmp_path / "run"
    code = main(["train", "bc", "--task", "walker2d", "--scale", "smoke", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists() and err.count("\n") == 0
    assert "`lwail data download mujoco/walker2d/expert-v0`" in err
