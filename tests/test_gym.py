"""Gymnasium environments: registration, the env checker, the natively batched vector env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import landing.gym_envs  # noqa: F401  (registers the ids)


@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_env_checker_passes(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_module_prefixed_id_works_without_importing_first():
    env = gym.make("landing.gym_envs:landing/Landing-v0")
    obs, _ = env.reset(seed=1)
    assert obs.shape == (10,) and np.isfinite(obs).all()
    env.close()


def test_basis_task_rewards_and_discrete_states():
    env = gym.make("landing/Basis1D-v0", latest_step=0)
    state, _ = env.reset(seed=0)
    assert env.observation_space.contains(state) and state[0] == 0 and state[4] == 3
    total, steps = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated) and steps < 600:
        state, r, terminated, truncated, info = env.step(2)
        total += r
        steps += 1
    assert terminated or truncated
    assert info["end"] in ("success", "fly_zone", "timeout", "min_altitude", "touchdown")
    assert total != 0.0
    env.close()


def test_make_vec_is_natively_batched_and_autoresets():
    venv = gym.make_vec("landing/Landing-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, landing.gym_envs.LandingVectorEnv)
    assert venv.unwrapped.core.veh.sim.n_envs == 4  # one simulator holds all four
    obs, _ = venv.reset(seed=3)
    assert obs.shape == (4, 10)
    ended = np.zeros(4, bool)
    for _ in range(560):
        obs, r, term, trunc, _ = venv.step(np.zeros((4, 2), np.float32))
        ended |= term | trunc
        if ended.all():
            break
    assert ended.all()  # zero attitude never lands in 23 s from a random start: all truncate or fail
    obs, r, term, trunc, _ = venv.step(np.zeros((4, 2), np.float32))
    assert not (term | trunc).any() and (r == 0).all()  # the autoreset step starts new episodes
    venv.close()


def test_same_seed_same_episode():
    runs = []
    for _ in range(2):
        env = gym.make("landing/Landing-v0")
        obs, _ = env.reset(seed=11)
        traj = [obs]
        for k in range(30):
            obs, *_ = env.step(np.array([0.3 * np.sin(k / 5), 0.2], np.float32))
            traj.append(obs)
        runs.append(np.array(traj))
        env.close()
    assert np.array_equal(runs[0], runs[1])
