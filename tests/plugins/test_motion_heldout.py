"""The held-out platform motions: their laws, bounds and per-episode draws."""

from __future__ import annotations

import numpy as np
import pytest

import landing
from landing.errors import ConfigError
from landing.plugins.motion_heldout import OrbitConfig, StopGoConfig, WanderConfig
from landing.registry import build_registry
from landing.testing import check_platform_motion

REG = build_registry()
CASE = landing.get_case("simulation-rpm1.6")


def _build(name: str, cfg, n: int = 4, seed: int = 0):
    m = REG.build("platform_motion", name, cfg, n_envs=n, case=CASE)
    m.reset(np.ones(n, bool), np.random.default_rng(seed))
    return m


@pytest.mark.parametrize("name", ["orbit", "stopgo", "wander"])
def test_conformance_after_a_reset(name):
    assert check_platform_motion(REG.get("platform_motion", name))["velocity_error_m_s"] < 1e-6
    m = _build(name, None)
    t = np.linspace(0, 40, 8001)[:, None] * np.ones(4)
    s = m.state(t)
    dt = t[1, 0] - t[0, 0]
    # velocity and acceleration are the derivatives of the position (central differences)
    np.testing.assert_allclose((s.position_m[2:] - s.position_m[:-2]) / (2 * dt), s.velocity_m_s[1:-1], atol=2e-3)
    assert np.all(s.position_m[..., 2] == 0)


def test_orbit_is_a_circle_at_constant_speed():
    s = _build("orbit", OrbitConfig(radius_m=1.5, speed_m_s=1.0)).state(np.linspace(0, 20, 200)[:, None] * np.ones(4))
    np.testing.assert_allclose(np.linalg.norm(s.position_m[..., :2], axis=-1), 1.5)
    np.testing.assert_allclose(np.linalg.norm(s.velocity_m_s, axis=-1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(s.acceleration_m_s2, axis=-1), 1.0 / 1.5)


def test_stopgo_accelerates_cruises_brakes_and_stands():
    cfg = StopGoConfig(half_length_m=2.0, speed_m_s=1.2, accel_m_s2=1.0, stop_s=2.0, heading_deg=90.0)
    m = _build("stopgo", cfg, n=1)
    m.phase_s[:] = 0.0
    t = np.linspace(0, 2 * (2 * 1.2 + (4 - 1.44) / 1.2 + 2.0), 4001)[:, None]
    s = m.state(t)
    speed = s.velocity_m_s[:, 0, 1]
    assert np.allclose(s.velocity_m_s[:, 0, 0], 0) and abs(speed).max() == pytest.approx(1.2)
    assert set(np.round(np.unique(s.acceleration_m_s2[:, 0, 1]), 6)) == {-1.0, 0.0, 1.0}
    assert np.mean(speed == 0.0) > 0.2  # it stands still between legs
    assert s.position_m[:, 0, 1].min() == pytest.approx(-2.0) and s.position_m[:, 0, 1].max() == pytest.approx(2.0)
    with pytest.raises(ConfigError, match="cannot be reached"):
        StopGoConfig(half_length_m=0.5, speed_m_s=2.0, accel_m_s2=1.0)
    with pytest.raises(ConfigError, match="cannot be reached"):  # found by fuzzing: speed^2 overflowed
        StopGoConfig(speed_m_s=1e300)


def test_wander_draws_a_new_bounded_path_each_reset():
    cfg = WanderConfig(radius_m=2.0, max_speed_m_s=1.2, max_accel_m_s2=0.8)
    m = _build("wander", cfg, n=16, seed=1)
    t = np.linspace(0, 60, 3001)[:, None] * np.ones(16)
    s = m.state(t)
    assert np.abs(s.position_m).max() <= 2.0 + 1e-9
    assert np.abs(s.velocity_m_s).max() <= 1.2 + 1e-9 and np.abs(s.acceleration_m_s2).max() <= 0.8 + 1e-9
    assert np.abs(s.velocity_m_s).max() > 0.3  # it does move
    first = s.position_m.copy()
    m.reset(np.ones(16, bool), np.random.default_rng(2))
    assert not np.allclose(m.state(t).position_m, first)
    again = _build("wander", cfg, n=16, seed=1)
    np.testing.assert_array_equal(again.state(t).position_m, first)  # reproducible from the stream
