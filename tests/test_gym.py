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


# ------------------------------------------------------------------ the envs as a benchmark (issue 24)

def _pd(obs):
    """A hand-tuned PD on the relative position and velocity (roll from y, pitch from x)."""
    p, v = obs[:2], obs[3:5]
    return np.clip([-(1.5 * p[1] + 1.5 * v[1]), 1.5 * p[0] + 1.5 * v[0]], -1, 1).astype(np.float32)


def _fly(env, seed, policy, limit=600):
    obs, _ = env.reset(seed=seed)
    rewards, infos = [], []
    for _ in range(limit):
        obs, r, term, trunc, info = env.step(policy(obs))
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            return np.array(rewards), infos, term, trunc
    raise AssertionError("the episode did not end")


def test_landing_reports_success_and_touchdown_at_episode_end():
    env = gym.make("landing/Landing-v0")
    assert env.spec.max_episode_steps == 527  # 23 s at 22.92 Hz, the evaluation's
    rewards, infos, term, _ = _fly(env, 0, _pd)
    assert all(i == {} for i in infos[:-1])  # nothing before the end
    end = infos[-1]
    assert term and end["is_success"] is True and rewards[-1] == 1.0
    assert end["outcome"]["end"] == "touchdown" and end["outcome"]["touchdown_offset_m"] < 0.5
    assert 0 < end["outcome"]["touchdown_rel_speed_m_s"] < 1.0
    # drifting away: a failure, reported as such, -1
    rewards, infos, term, _ = _fly(env, 0, lambda o: np.array([0.0, -1.0], np.float32))
    assert term and infos[-1]["is_success"] is False and rewards[-1] == -1.0
    assert infos[-1]["outcome"]["end"] == "fly_zone"
    env.close()


def test_landing_timeout_is_a_truncation_with_zero_reward():
    env = gym.make("landing/Landing-v0", platform="static")
    env.unwrapped.core.max_steps = 10_000  # only the TimeLimit wrapper of the spec cuts the episode
    env.reset(seed=4)
    for k in range(527):
        _, r, term, trunc, _ = env.step(np.zeros(2, np.float32))
        if term:
            break
    # a zero attitude from 2.5 m descends at 0.1 m/s: 23 s is too short to reach the platform
    assert not term and trunc and k == 526 and r == 0.0
    env.close()


def test_dense_reward_is_the_paper_reward_plus_potential_differences():
    paper = gym.make("landing/Landing-v0")
    dense = gym.make("landing/Landing-v0", reward="dense")
    rp, _, _, _ = _fly(paper, 2, _pd)
    rd, infos, _, _ = _fly(dense, 2, _pd)
    assert len(rp) == len(rd) and infos[-1]["is_success"]
    shaping = rd - rp
    assert np.all(shaping[-1] == 0.0) and shaping[:-1].sum() > 0.5  # closing in on the platform pays
    with pytest.raises(Exception, match="reward 'sparse' is not one of paper, dense"):
        gym.make("landing/Landing-v0", reward="sparse")
    paper.close()
    dense.close()


@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_seeded_reset_is_reproducible_whatever_ran_before(env_id):
    env = gym.make(env_id)
    first = [env.reset(seed=5)[0]]
    for k in range(2):
        for _ in range(30):
            env.step(env.action_space.sample())
        first.append(env.reset(seed=5)[0])
    fresh = gym.make(env_id)
    first.append(fresh.reset(seed=5)[0])
    for obs in first[1:]:
        assert np.array_equal(obs, first[0])
    env.close()
    fresh.close()


@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_reset_after_close_works(env_id):
    env = gym.make(env_id)
    a, _ = env.reset(seed=1)
    env.close()
    b, _ = env.reset(seed=1)
    assert np.array_equal(a, b)
    env.step(env.action_space.sample())
    env.close()
    venv = gym.make_vec("landing/Landing-v0", num_envs=2, vectorization_mode="vector_entry_point")
    a, _ = venv.reset(seed=2)
    venv.close()
    b, _ = venv.reset(seed=2)
    assert np.array_equal(a, b)
    venv.close()


@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_render_rgb_array_shows_vehicle_and_platform(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=3)
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    assert ((r > g + 60) & (r > b + 60)).sum() > 100  # the red platform is in view
    assert ((b > r + 60) & (b > g + 60)).sum() > 3  # the blue vehicle body too
    for _ in range(5):
        env.step(env.action_space.sample())
    assert not np.array_equal(env.render(), frame)  # it moves
    env.close()
    with pytest.raises(Exception, match="use 'rgb_array'"):
        gym.make(env_id, render_mode="ansi")


@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_render_human_shows_every_frame_in_a_window(env_id, monkeypatch):
    """render_mode="human" (Gymnasium's convention): reset() and step() draw the frame in a pygame
    window, render() returns None; the window shows what rgb_array returns for the same state.
    Headless here: pygame's dummy video driver keeps the window in memory."""
    pytest.importorskip("pygame")  # landing[render]; CI installs it (the test extra)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    human, rgb = gym.make(env_id, render_mode="human"), gym.make(env_id, render_mode="rgb_array")
    obs, _ = human.reset(seed=3)
    rgb.reset(seed=3)
    window = human.unwrapped.window

    def same_picture(a, b):  # a fresh GL context's first frame differs from later ones by 1 in ~10 pixels
        diff = np.abs(a.astype(int) - b.astype(int))
        return diff.max() <= 2 and (diff > 0).any(-1).mean() < 1e-3

    assert human.render() is None and window is not None
    assert same_picture(window.pixels(), rgb.render())
    first = window.pixels()
    for _ in range(4):
        act = _pd(obs) if env_id.endswith("Landing-v0") else 0
        obs, *_ = human.step(act)
        rgb.step(act)
        assert same_picture(window.pixels(), rgb.render())
    assert not np.array_equal(window.pixels(), first)  # the window follows the flight
    human.close()
    rgb.close()
    assert human.unwrapped.window is None


def test_rendering_does_not_change_the_trajectory():
    runs = []
    for mode in (None, "rgb_array"):
        env = gym.make("landing/Landing-v0", render_mode=mode)
        obs, _ = env.reset(seed=8)
        traj = []
        for _ in range(25):
            obs, *_ = env.step(_pd(obs))
            env.render()
            traj.append(obs)
        runs.append(np.array(traj))
        env.close()
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
@pytest.mark.parametrize("env_id", ["landing/Basis1D-v0", "landing/Landing-v0"])
def test_checkers_pass_with_render(env_id, mode, monkeypatch):
    """Gymnasium's check_env and Stable-Baselines3's (render check included) on every env id and
    render mode."""
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")  # landing[sb3]
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(env_id, render_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded Box observation warning
        check_env(env.unwrapped)
        sb3_checker.check_env(env.unwrapped, warn=True, skip_render_check=False)
    env.close()


def test_vector_env_reports_episode_ends_with_masks():
    venv = gym.make_vec("landing/Landing-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=0)
    seen = np.zeros(3, bool)
    for _ in range(600):
        act = np.stack([_pd(o) for o in obs])
        obs, r, term, trunc, info = venv.step(act)
        if (term | trunc).any():
            assert np.array_equal(info["_is_success"], term | trunc)
            assert np.array_equal(info["is_success"][term | trunc], r[term | trunc] == 1.0)
            seen |= term | trunc
        if seen.all():
            break
    assert seen.all()
    venv.close()
