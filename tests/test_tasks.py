"""The task registry: every env makes with its registered sizes; scores; the short torso."""

from __future__ import annotations

import numpy as np
import pytest

from lwail.envs.mismatch import short_torso_xml
from lwail.errors import UserError
from lwail.tasks import TASKS, get_task


@pytest.mark.parametrize("name", list(TASKS))
def test_env_has_the_registered_sizes_and_episode_length(name):
    task = get_task(name)
    env = task.make_env()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (task.obs_dim,) == env.observation_space.shape
    assert env.action_space.shape == (task.act_dim,)
    assert env.spec.max_episode_steps == task.max_episode_steps
    obs, *_ = env.step(env.action_space.sample())
    assert obs.shape == (task.obs_dim,)
    env.close()


@pytest.mark.parametrize("name", list(TASKS))
def test_reference_scores_normalize_to_0_and_100(name):
    task = get_task(name)
    assert task.normalized_score(task.ref_min_score) == pytest.approx(0.0)
    assert task.normalized_score(task.ref_max_score) == pytest.approx(100.0)


def test_unknown_task_lists_the_valid_ones():
    with pytest.raises(UserError, match=r"unknown task 'hoper'.*hopper"):
        get_task("hoper")


def test_short_torso_model_is_cached_and_halves_the_torso(tmp_path, monkeypatch):
    monkeypatch.setenv("LWAIL_CACHE", str(tmp_path))
    path = short_torso_xml()
    assert path.parent == tmp_path / "assets"
    stamp = path.stat().st_mtime_ns
    assert short_torso_xml() == path and path.stat().st_mtime_ns == stamp  # written once

    normal = get_task("halfcheetah").make_env().unwrapped.model
    short = get_task("halfcheetah-mismatch").make_env().unwrapped.model
    # A capsule's size[1] is its half-length; the thighs hang from the torso's ends.
    assert short.geom("torso").size[1] == pytest.approx(normal.geom("torso").size[1] / 2)
    for leg in ("bthigh", "fthigh"):
        assert short.body(leg).pos[0] == pytest.approx(normal.body(leg).pos[0] / 2)
    assert short.geom("head").pos[0] == pytest.approx(normal.geom("head").pos[0] - 0.25)
    assert np.array_equal(short.body("bshin").pos, normal.body("bshin").pos)


def test_halfcheetah_loads_without_mujocos_settotalmass_warning(capfd):
    for name in ("halfcheetah", "halfcheetah-mismatch"):
        get_task(name).make_env().reset(seed=0)
    assert "settotalmass" not in capfd.readouterr().err
