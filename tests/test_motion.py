"""Platform motions (METHOD.md section 6, A1): static, rpm and eight, built through the registry.

The periodic motions are position sinusoids with a per-episode random phase t0 ~ U(0, N_ep dt):
x = r sin(omega (t + t0)), omega = v / r. Velocities and accelerations are checked against
central differences of the positions (and of the velocities), so a sign or factor error in the
analytic derivatives fails.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import landing
from landing.plugins.motion_basic import EightConfig, RpmConfig, StaticConfig
from landing.registry import build_registry

SIM = landing.get_case("simulation-rpm1.6")
HW = landing.get_case("hardware-rpm0.4")
PHASE_MAX_S = 458 / 22.92  # N_ep dt = int(22.92 * 20) / 22.92 = 19.983 s
H = 1e-5  # central-difference step (s)


def make(name, n=3, config=None, case=SIM):
    return build_registry().build("platform_motion", name, config, n_envs=n, case=case)


def times(n):
    return np.array([0.0, 0.37, 1.9, 4.2, 11.0])[:, None] + np.zeros(n)  # (T, N)


def check_derivatives(motion, n):
    t = times(n)
    s = motion.state(t)
    vel_num = (motion.state(t + H).position_m - motion.state(t - H).position_m) / (2 * H)
    acc_num = (motion.state(t + H).velocity_m_s - motion.state(t - H).velocity_m_s) / (2 * H)
    assert s.position_m.shape == (len(t), n, 3)
    assert s.velocity_m_s == pytest.approx(vel_num, abs=1e-6)
    assert s.acceleration_m_s2 == pytest.approx(acc_num, abs=1e-6)
    return s


# ------------------------------------------------------------------ static


def test_static_stands_still_at_its_position():
    m = make("static", 2, StaticConfig(x_m=1.5, y_m=-0.5))
    m.reset(np.ones(2, bool), np.random.default_rng(0))
    s = check_derivatives(m, 2)
    assert (s.position_m == np.array([1.5, -0.5, 0.0])).all()
    assert (s.velocity_m_s == 0).all() and (s.acceleration_m_s2 == 0).all()


def test_static_default_is_the_origin():
    s = make("static", 1).state(np.array([3.0]))
    assert (s.position_m == 0).all()


# ------------------------------------------------------------------ rpm


def test_rpm_from_the_case():
    m = make("rpm", 3)
    m.reset(np.ones(3, bool), np.random.default_rng(1))
    s = check_derivatives(m, 3)
    tp = times(3) + m.phase_s
    # r = 2 m, omega = 1.6 / 2 = 0.8 rad/s: x = 2 sin(0.8 t'), u = 1.6 cos(0.8 t'), a = -1.28 sin(0.8 t')
    assert s.position_m[..., 0] == pytest.approx(2.0 * np.sin(0.8 * tp), abs=1e-12)
    assert s.velocity_m_s[..., 0] == pytest.approx(1.6 * np.cos(0.8 * tp), abs=1e-12)
    assert s.acceleration_m_s2[..., 0] == pytest.approx(-1.28 * np.sin(0.8 * tp), abs=1e-12)
    # rectilinear: nothing along y or z
    for arr in (s.position_m, s.velocity_m_s, s.acceleration_m_s2):
        assert (arr[..., 1:] == 0).all()


def test_rpm_peak_speed_radius_and_acceleration():
    m = make("rpm", 1)
    t = np.linspace(0, 2 * math.pi / 0.8, 4001)[:, None]  # one period, 7.854 s
    s = m.state(t)
    assert np.abs(s.position_m[..., 0]).max() == pytest.approx(2.0, abs=1e-6)
    assert np.abs(s.velocity_m_s[..., 0]).max() == pytest.approx(1.6, abs=1e-6)
    assert np.abs(s.acceleration_m_s2[..., 0]).max() == pytest.approx(1.28, abs=1e-6)  # a_mp,max


def test_rpm_speed_and_radius_from_the_config():
    m = make("rpm", 2, RpmConfig(speed_m_s=0.4, radius_m=1.0))
    m.reset(np.ones(2, bool), np.random.default_rng(2))
    s = check_derivatives(m, 2)
    tp = times(2) + m.phase_s
    # omega = 0.4 / 1 = 0.4 rad/s
    assert s.position_m[..., 0] == pytest.approx(np.sin(0.4 * tp), abs=1e-12)
    assert s.velocity_m_s[..., 0] == pytest.approx(0.4 * np.cos(0.4 * tp), abs=1e-12)


def test_rpm_speed_zero_is_static():
    s = make("rpm", 2, RpmConfig(speed_m_s=0.0)).state(times(2))
    assert (s.position_m == 0).all() and (s.velocity_m_s == 0).all()


def test_rpm_lateral_motion():
    # lateral speed 0.6 m/s on a 1.5 m radius: y = 1.5 sin(0.4 t'), v = 0.6 cos(0.4 t')
    m = make("rpm", 2, RpmConfig(lateral_speed_m_s=0.6, lateral_radius_m=1.5))
    s = check_derivatives(m, 2)
    t = times(2)
    assert s.position_m[..., 1] == pytest.approx(1.5 * np.sin(0.4 * t), abs=1e-12)
    assert s.position_m[..., 0] == pytest.approx(2.0 * np.sin(0.8 * t), abs=1e-12)


def test_rpm_hardware_case():
    # hardware: r = 0.5 m, v = 0.4 m/s -> omega 0.8 rad/s, a_max 0.32 m/s^2
    m = make("rpm", 1, case=HW)
    s = check_derivatives(m, 1)
    assert s.position_m[..., 0] == pytest.approx(0.5 * np.sin(0.8 * times(1)), abs=1e-12)


@pytest.mark.parametrize("config", [dict(speed_m_s=-1.0), dict(radius_m=0.0), dict(lateral_radius_m=-2.0)])
def test_rpm_invalid_config(config):
    with pytest.raises(landing.ConfigError, match=next(iter(config))):
        RpmConfig(**config)


# ------------------------------------------------------------------ eight


def test_eight_shape():
    m = make("eight", 2)
    m.reset(np.ones(2, bool), np.random.default_rng(3))
    s = check_derivatives(m, 2)
    tp = times(2) + m.phase_s
    # r [sin(w t), sin(w t / 2)], w = 1.6 / 2 = 0.8: y speed amplitude 2 * 0.4 = 0.8 = v / 2
    assert s.position_m[..., 0] == pytest.approx(2.0 * np.sin(0.8 * tp), abs=1e-12)
    assert s.position_m[..., 1] == pytest.approx(2.0 * np.sin(0.4 * tp), abs=1e-12)
    assert s.velocity_m_s[..., 1] == pytest.approx(0.8 * np.cos(0.4 * tp), abs=1e-12)
    assert (s.position_m[..., 2] == 0).all()


def test_eight_from_the_config():
    m = make("eight", 1, EightConfig(speed_m_s=0.8, radius_m=1.0))
    s = check_derivatives(m, 1)
    t = times(1)
    # w = 0.8 / 1 = 0.8: x = sin(0.8 t), y = sin(0.4 t)
    assert s.position_m[..., 0] == pytest.approx(np.sin(0.8 * t), abs=1e-12)
    assert s.position_m[..., 1] == pytest.approx(np.sin(0.4 * t), abs=1e-12)
    # the shape closes after 2 x-periods: 4 pi / 0.8 = 15.708 s
    end = m.state(np.array([[4 * math.pi / 0.8]]))
    assert end.position_m[0, 0, :2] == pytest.approx([0.0, 0.0], abs=1e-9)


# ------------------------------------------------------------------ random phase per reset


def test_phase_is_redrawn_only_for_masked_envs():
    m = make("rpm", 3)
    rng = np.random.default_rng(4)
    m.reset(np.array([True, True, True]), rng)
    first = m.phase_s.copy()
    assert ((first >= 0) & (first < PHASE_MAX_S)).all()
    m.reset(np.array([True, False, True]), rng)
    assert m.phase_s[1] == first[1]
    assert m.phase_s[0] != first[0] and m.phase_s[2] != first[2]
    # the phase moves the platform: env 1 kept its position, env 0 did not
    before = 2.0 * np.sin(0.8 * first)
    now = m.state(np.zeros(3)).position_m[:, 0]
    assert now[1] == pytest.approx(before[1], abs=1e-12)
    assert now[0] != pytest.approx(before[0], abs=1e-6)


def test_phase_is_uniform_on_zero_to_episode_length():
    n = 20_000
    m = make("rpm", n)
    m.reset(np.ones(n, bool), np.random.default_rng(5))
    ph = m.phase_s
    # U(0, 19.983): mean 9.99, std 19.983 / sqrt(12) = 5.77; min ~0, max ~19.98
    assert ph.min() >= 0.0 and ph.max() < PHASE_MAX_S
    assert ph.max() > PHASE_MAX_S - 0.01 and ph.min() < 0.01
    assert ph.mean() == pytest.approx(PHASE_MAX_S / 2, abs=0.15)
    assert ph.std() == pytest.approx(PHASE_MAX_S / math.sqrt(12), abs=0.1)
    # so the initial platform velocity is 1.6 cos(0.8 t0), not 0 (A1): spread over [-1.6, 1.6]
    v0 = m.state(np.zeros(n)).velocity_m_s[:, 0]
    assert v0.min() < -1.5 and v0.max() > 1.5


def test_phase_range_follows_the_case_episode_length():
    n = 5000
    case = landing.get_case("simulation-rpm0.8")  # 229 steps / 11.46 Hz = 19.983 s as well
    m = make("eight", n, case=case)
    m.reset(np.ones(n, bool), np.random.default_rng(6))
    assert m.phase_s.max() < 229 / 11.46 and m.phase_s.max() > 229 / 11.46 - 0.05



# ------------------------------------------------------------------ every registered motion


@pytest.mark.parametrize("name", build_registry().names("platform_motion"))
def test_every_registered_motion_meets_the_contract(name):
    """landing.testing.check_platform_motion on each motion the registry holds (third parties'
    included): derivatives, shapes, reset(mask) and, for a deck with an attitude, the 6-DoF rules."""
    from landing.testing import check_platform_motion

    reg = build_registry()
    out = check_platform_motion(reg.get("platform_motion", name), registry=reg)
    assert out["velocity_error_m_s"] < 1e-5
