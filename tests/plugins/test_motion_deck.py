"""The deck motions (incline, stewart, ship): attitude and derivatives, the sea's statistics,
the vessel's response per degree of freedom, the limits, per-episode draws, --platform."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

import landing
from landing.errors import ConfigError, UnknownComponentError
from landing.plugins.motion_deck import InclineConfig, ShipConfig, Spectrum, StewartConfig, _waves
from landing.randomize import RandomizeConfig, Randomizer
from landing.registry import build_registry
from landing.rotation import quat_to_matrix
from landing.runs.config import load_run_config
from landing.testing import ConformanceError, check_platform_motion

REG = build_registry()
CASE = landing.get_case("simulation-rpm1.6")
TALL = CASE.replace(z_init_eval_m=4.0)  # room for the heave of sea state 4


def build(name, cfg=None, n=4, seed=0, case=CASE):
    m = REG.build("platform_motion", name, cfg, n_envs=n, case=case)
    m.reset(np.ones(n, bool), np.random.default_rng(seed))
    return m


def tilt_deg(q):
    return np.degrees(np.arccos(np.clip(quat_to_matrix(q)[..., 2, 2], -1, 1)))


@pytest.mark.parametrize("name,cfg", [
    ("incline", InclineConfig(roll_deg=5.0, pitch_deg=-12.0, horizontal="rpm", horizontal_config={"speed_m_s": 0.8})),
    ("stewart", StewartConfig(horizontal="eight")),
    ("ship", ShipConfig(sea_state=2, horizontal="rpm", bow_deg=40.0)),
    ("ship", ShipConfig(sea_state=3, spectrum=Spectrum.JONSWAP, wave_heading_deg=60.0, forward_speed_m_s=0.0)),
])
def test_contract_with_a_horizontal_motion(name, cfg):
    out = check_platform_motion(REG.get("platform_motion", name), config=cfg, registry=REG)
    assert out["angular_velocity_error_rad_s"] < 1e-6 and out["velocity_error_m_s"] < 1e-6


def test_the_contract_catches_a_wrong_angular_velocity():
    class Wrong:  # rolls at 0.5 rad/s but reports the rate about the wrong axis
        def state(self, t_s):
            t = np.asarray(t_s, float)
            z = np.zeros(t.shape + (3,))
            half = 0.25 * t
            q = np.stack([np.cos(half), np.sin(half), 0 * t, 0 * t], -1)
            w = np.zeros(t.shape + (3,))
            w[..., 1] = 0.5
            return landing.PlatformState(z, z.copy(), z.copy(), q, w)

    comp = SimpleNamespace(build=lambda config, **_: Wrong())
    with pytest.raises(ConformanceError, match="angular velocity differs"):
        check_platform_motion(comp)


class _Rocking:
    """A deck rocking in roll at 0.5 rad/s amplitude rate; knobs break one rule each."""

    def __init__(self, scale=1.0, amplitude=0.2, reset_all=False):
        self.scale, self.amplitude, self.reset_all = scale, amplitude, reset_all
        self.phase = np.zeros(3)

    def reset(self, mask, rng):
        self.phase[np.ones(3, bool) if self.reset_all else mask] = rng.uniform(0, 6, 3 if self.reset_all else
                                                                              int(mask.sum()))

    def state(self, t_s):
        t = np.asarray(t_s, float) + self.phase
        roll = self.amplitude * np.sin(2.5 * t)
        z = np.zeros(t.shape + (3,))
        q = self.scale * np.stack([np.cos(roll / 2), np.sin(roll / 2), 0 * t, 0 * t], -1)
        w = np.zeros(t.shape + (3,))
        w[..., 0] = self.amplitude * 2.5 * np.cos(2.5 * t)
        return landing.PlatformState(z, z.copy(), z.copy(), q, w)


@pytest.mark.parametrize("kwargs,match", [
    ({}, None),
    ({"scale": 1.001}, "not unit"),
    ({"amplitude": 0.6}, "the deck tilts 34.38 deg, beyond the 30 deg"),
    ({"reset_all": True}, r"reset\(mask\) changed quaternion_wxyz of an environment outside the mask"),
])
def test_the_contract_catches_each_broken_rule(kwargs, match):
    comp = SimpleNamespace(build=lambda config, **_: _Rocking(**kwargs))
    if match is None:
        assert check_platform_motion(comp)["max_tilt_deg"] == pytest.approx(math.degrees(0.2), abs=0.01)
        return
    with pytest.raises(ConformanceError, match=match):
        check_platform_motion(comp)


def test_incline_is_the_tilt_asked_for_on_the_horizontal_path():
    m = build("incline", InclineConfig(roll_deg=0.0, pitch_deg=12.0, horizontal="rpm"))
    rpm = build("rpm")
    t = np.linspace(0, 10, 50)[:, None] * np.ones(4)
    s, h = m.state(t), rpm.state(t)
    np.testing.assert_allclose(tilt_deg(s.quaternion_wxyz), 12.0, atol=1e-9)
    np.testing.assert_allclose(s.angular_velocity_rad_s, 0.0)
    np.testing.assert_allclose(s.position_m[..., :2], h.position_m[..., :2])  # rpm's path, same phases
    np.testing.assert_allclose(s.position_m[..., 2], 0.0)  # at 12 deg the deck's corners stay above the ground
    # at 28 deg the origin is lifted just enough for the lowest deck corner to touch the ground
    steep = build("incline", InclineConfig(roll_deg=28.0, pitch_deg=0.0))
    geom = landing.PlatformGeometry(size_xy_m=CASE.platform_size_m)
    tilt = math.radians(28.0)
    low = steep.base_height_m[0] + geom.top_height_m * math.cos(tilt) - geom.size_xy_m / math.sqrt(2) * math.sin(tilt)
    assert steep.base_height_m.min() > 0.05 and low == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(steep.state(t).position_m[..., 2] - steep.base_height_m, 0.0, atol=1e-12)


def test_stewart_heave_is_its_sum_of_sines_and_stays_within_the_amplitudes():
    cfg = StewartConfig(heave_amplitudes_m=(0.2, 0.05), heave_periods_s=(4.0, 1.5), roll_amplitudes_deg=(8.0,),
                        roll_periods_s=(5.0,), pitch_amplitudes_deg=(), pitch_periods_s=())
    m = build("stewart", cfg, n=3)
    t = np.arange(0, 200, 0.05)[:, None] * np.ones(3)
    s = m.state(t)
    heave = s.position_m[..., 2] - m.base_height_m
    assert np.abs(heave).max() <= 0.25 + 1e-12 and np.abs(heave).max() > 0.2  # peaks come close to the sum
    np.testing.assert_allclose(heave.std(0), math.sqrt((0.2 ** 2 + 0.05 ** 2) / 2), rtol=0.03)
    np.testing.assert_allclose(tilt_deg(s.quaternion_wxyz).max(), 8.0, atol=0.01)  # roll only: tilt = |roll|
    assert not np.allclose(heave[:, 0], heave[:, 1])  # phases differ per environment


@pytest.mark.parametrize("spectrum", list(Spectrum))
@pytest.mark.parametrize("sea_state", [2, 5])
def test_the_sampled_sea_has_the_significant_wave_height_of_its_state(spectrum, sea_state):
    cfg = ShipConfig(sea_state=sea_state, spectrum=spectrum, forward_speed_m_s=0.0)
    m = REG.build("platform_motion", "ship", cfg, n_envs=4, case=landing.get_case("simulation-rpm1.6").replace(
        z_init_eval_m=20.0, z_init_train_m=20.0))
    m.reset(np.ones(4, bool), np.random.default_rng(3))
    t = np.arange(0, 3600, 0.25)[:, None] * np.ones(4)
    elev = m.wave_elevation(t)
    hs = _waves.SEA_STATES[sea_state][0][2]
    np.testing.assert_allclose(4 * elev.std(0), hs, rtol=0.03)
    # the spectrum's shape: the share of the variance below the peak frequency (PM: exp(-5/4))
    freq = np.fft.rfftfreq(t.shape[0], 0.25) * 2 * np.pi
    power = np.abs(np.fft.rfft(elev - elev.mean(0), axis=0)) ** 2
    below = power[freq < 2 * np.pi / cfg.wave(sea_state)[1]].sum(0) / power.sum(0)
    cdf, x = _waves.quantile_table(spectrum.value, cfg.jonswap_gamma)
    np.testing.assert_allclose(below, np.interp(1.0, x, cdf), atol=0.04)
    if spectrum is Spectrum.PIERSON_MOSKOWITZ:
        assert np.interp(1.0, x, cdf) == pytest.approx(math.exp(-1.25), abs=2e-3)


def test_the_vessel_response_is_applied_per_degree_of_freedom():
    case = CASE.replace(z_init_eval_m=20.0, z_init_train_m=20.0)
    t = np.arange(0, 1800, 0.25)[:, None] * np.ones(2)
    # head seas: no roll; beam seas: no pitch (no wave slope along the hull)
    for heading, zero in ((180.0, 1), (90.0, 2)):
        m = REG.build("platform_motion", "ship", ShipConfig(sea_state=4, wave_heading_deg=heading), n_envs=2,
                      case=case)
        m.reset(np.ones(2, bool), np.random.default_rng(0))
        x, _, _ = m.sines.evaluate(t)
        assert np.abs(x[..., zero]).max() < 1e-9
        assert np.abs(x[..., 3 - zero]).max() > 0.01
    # the deck's heave has the variance the heave RAO gives the sampled components
    cfg = ShipConfig(sea_state=4, wave_heading_deg=150.0)
    m = REG.build("platform_motion", "ship", cfg, n_envs=2, case=case)
    m.reset(np.ones(2, bool), np.random.default_rng(0))
    heave = m.state(t).position_m[..., 2] - m.base_height_m
    amp, we = m.sines.elevation[:, 0], m.sines.elevation[:, 1]
    omega = np.array([np.interp(we[i], *_omega_of_encounter(cfg)) for i in range(2)])
    h3 = _waves.heave_pitch_rao(omega, 5.0, math.radians(150.0), 30.0, 7.0, 1.8)[0]
    np.testing.assert_allclose(heave.std(0), np.sqrt((amp ** 2 * h3 ** 2).sum(-1) / 2), rtol=0.05)
    elev = m.wave_elevation(t)
    assert 0.4 < heave.std(0).min() / elev.std(0).max() < 1.0  # a small hull follows most of the sea's heave


def test_a_deck_aft_of_the_centre_heaves_with_the_pitch_too():
    case = CASE.replace(z_init_eval_m=20.0, z_init_train_m=20.0)
    t = np.arange(0, 1800, 0.25)[:, None] * np.ones(2)
    out = []
    for aft in (0.0, 9.0):
        m = REG.build("platform_motion", "ship", ShipConfig(sea_state=3, deck_aft_m=aft), n_envs=2, case=case)
        m.reset(np.ones(2, bool), np.random.default_rng(4))  # the same components for both
        x, _, _ = m.sines.evaluate(t)
        out.append(x)
    centre, aft = out
    np.testing.assert_allclose(aft[..., 1:], centre[..., 1:])  # the same roll and pitch
    expected = centre[..., 0] + 9.0 * centre[..., 2]  # z_deck = z + x_aft pitch (small angles)
    np.testing.assert_allclose(aft[..., 0], expected, atol=1e-12)


def test_a_trial_that_would_tilt_beyond_the_limit_is_drawn_again():
    # beam seas, a lightly damped 9 s roll at sea state 5: 3 sigma is 28.5 deg, some trials peak above 30
    cfg = ShipConfig(sea_state=5, wave_heading_deg=90.0, roll_damping_ratio=0.05, roll_period_s=9.0)
    tall = CASE.replace(z_init_eval_m=100.0, z_init_train_m=100.0)
    m = build("ship", cfg, n=40, seed=0, case=tall)
    assert m.draw_counts["draws"] == 40 and m.draw_counts["redrawn"] > 0
    t = np.arange(0, 56, 0.01)[:, None] * np.ones(40)
    assert 28.0 < tilt_deg(m.state(t).quaternion_wxyz).max() <= 30.0


def _omega_of_encounter(cfg):
    omega = np.linspace(0.2, 4.0, 20001)
    we = np.abs(_waves.encounter(omega, cfg.forward_speed_m_s, math.radians(cfg.wave_heading_deg)))
    return we, omega  # monotonic on this band at 5 m/s, 150 deg


def test_closed_form_raos_have_their_long_and_short_wave_limits():
    long, short = np.array([0.05]), np.array([6.0])
    h3, _, h5, _ = _waves.heave_pitch_rao(long, 0.0, math.pi, 30.0, 7.0, 1.8)
    assert h3[0] == pytest.approx(1.0, abs=0.01)  # the hull rides a long wave
    assert h5[0] == pytest.approx(long[0] ** 2 / 9.81, rel=0.02)  # and takes its slope
    h3, _, h5, _ = _waves.heave_pitch_rao(short, 0.0, math.pi, 30.0, 7.0, 1.8)
    assert h3[0] < 0.01 and h5[0] < 1e-3  # short waves average out along the hull
    r4, _ = _waves.roll_rao(np.array([2 * math.pi / 5.0]), 0.0, math.pi / 2, 1.8, 5.0, 0.1)
    k = (2 * math.pi / 5.0) ** 2 / 9.81
    assert r4[0] == pytest.approx(k * math.exp(-k * 1.8) / (2 * 0.1), rel=1e-6)  # resonance: 1 / (2 zeta)


@pytest.mark.parametrize("make,match", [
    (lambda: ShipConfig(sea_state=1), "outside the spectrum's table: WMO sea states 2..8"),
    (lambda: ShipConfig(sea_state=9), "WMO sea states 2..8"),
    (lambda: ShipConfig(sea_state=4, significant_wave_height_m=3.0), r"in \[1.25, 2.5\]"),
    (lambda: InclineConfig(pitch_deg=31.0), "31.0 deg, beyond the 30 deg"),
    (lambda: InclineConfig(roll_deg=25.0, pitch_deg=20.0), "beyond the 30 deg"),
    (lambda: StewartConfig(roll_amplitudes_deg=(20.0, 15.0)), "peak tilt"),
    (lambda: ShipConfig(sea_state=8, wave_heading_deg=90.0), "3-sigma tilt at sea state 8"),
    (lambda: StewartConfig(heave_periods_s=(5.0,)), "same length"),
    (lambda: InclineConfig(horizontal="ship"), "must be a level motion"),
])
def test_bad_parameters_are_one_line_errors_naming_the_limit(make, match):
    with pytest.raises(ConfigError, match=match) as info:
        make()
    assert "\n" not in str(info.value)


def test_a_heave_the_fly_zone_cannot_contain_is_refused_before_flying():
    with pytest.raises(ConfigError, match=r"above the fly zone's limit 2.00 m .* at least 3.29"):
        REG.build("platform_motion", "ship", ShipConfig(sea_state=4), n_envs=1, case=CASE)
    build("ship", ShipConfig(sea_state=4), case=TALL)  # a taller start holds it
    with pytest.raises(ConfigError, match="peak heave"):
        REG.build("platform_motion", "stewart", StewartConfig(heave_amplitudes_m=(1.0, 0.6)), n_envs=1, case=CASE)
    with pytest.raises(ConfigError, match="below the ground"):
        REG.build("platform_motion", "stewart", StewartConfig(base_height_m=0.0), n_envs=1, case=CASE)
    with pytest.raises(UnknownComponentError, match="unknown platform motion 'rmp'"):
        REG.build("platform_motion", "ship", ShipConfig(sea_state=2, horizontal="rmp"), n_envs=1, case=CASE)
    with pytest.raises(ConfigError, match="unknown key 'ship.horizontal_config.sped_m_s'"):
        REG.build("platform_motion", "ship", ShipConfig(sea_state=2, horizontal="rpm",
                                                         horizontal_config={"sped_m_s": 1.0}), n_envs=1, case=CASE)


def test_sea_states_and_horizontal_keys_per_environment():
    m = build("ship", ShipConfig(sea_state=2, horizontal="rpm"), n=4, case=TALL)
    assert set(m.randomizable) == {"sea_state", "wave_heading_deg", "forward_speed_m_s", "speed_m_s", "radius_m",
                                   "lateral_speed_m_s"}
    t = np.arange(0, 1200, 0.25)[:, None] * np.ones(4)
    before = m.state(t)
    mask = np.array([False, True, False, True])
    m.set_params(mask, sea_state=np.array([4.0, 3.0]), speed_m_s=np.array([0.4, 0.4]))
    np.testing.assert_array_equal(m.param("sea_state"), [2, 4, 2, 3])
    after = m.state(t)
    for name in ("position_m", "quaternion_wxyz"):
        np.testing.assert_array_equal(getattr(after, name)[:, ~mask], getattr(before, name)[:, ~mask])
    hs = 4 * m.wave_elevation(t).std(0)
    np.testing.assert_allclose(hs, [0.3, 1.88, 0.3, 0.88], rtol=0.05)
    assert np.abs(after.velocity_m_s[:, mask, 0]).max() <= 0.4 + 1e-9  # rpm's speed, drawn per environment
    with pytest.raises(ConfigError, match="sea_state = 9"):
        m.set_params(mask, sea_state=np.array([9.0, 2.0]))
    with pytest.raises(ConfigError, match="cannot be set per environment"):
        m.set_params(mask, length_m=np.array([10.0, 10.0]))


def _vehicle(motion, n):
    observer = SimpleNamespace(param=lambda name: np.zeros(n), set_params=lambda mask, **v: None,
                               reserve_delay=lambda k: None)
    wind = SimpleNamespace(mean_speed_m_s=np.zeros(n), direction_deg=np.zeros(n), mean_vertical_m_s=np.zeros(n))
    return SimpleNamespace(motion=motion, observer=observer, wind=wind, true_vehicle=landing.HUMMINGBIRD,
                           sim=SimpleNamespace(features=()))


def test_the_randomizer_draws_sea_states_and_checks_their_limits_first():
    m = build("ship", ShipConfig(sea_state=2), n=6, case=TALL)
    rand = Randomizer(RandomizeConfig(motion={"sea_state": {"integers": [2, 4]}}), _vehicle(m, 6))
    drawn = rand.apply(_vehicle(m, 6), np.ones(6, bool), np.random.default_rng(5))["motion.sea_state"]
    assert set(drawn) <= {2.0, 3.0, 4.0} and len(set(drawn)) > 1
    np.testing.assert_array_equal(m.param("sea_state"), drawn)
    for spec, match in (({"integers": [2, 9]}, "sea_state = 9.0 is outside"),
                        ({"integers": [2, 5]}, "fly zone's limit"),
                        ({"normal": [3, 1]}, "sea_state = -inf")):
        with pytest.raises(ConfigError, match=match):
            Randomizer(RandomizeConfig(motion={"sea_state": spec}), _vehicle(m, 6))
    tilted = build("incline", InclineConfig(pitch_deg=12.0), n=2)
    with pytest.raises(ConfigError, match="roll_deg = -29, pitch_deg = 12 is 31.4 deg, beyond the 30 deg"):
        Randomizer(RandomizeConfig(motion={"roll_deg": {"uniform": [-29.0, 10.0]}}), _vehicle(tilted, 2))


def _platform(choice, data=None):
    cfg = load_run_config(REG, data or {}, {"platform": choice}, {})
    return cfg.component("platform")


def test_platform_option_takes_the_motions_keys():
    name, cfg = _platform("ship:sea_state=2,components=8,horizontal=rpm,horizontal_config.speed_m_s=1.2")
    assert name == "ship" and cfg == ShipConfig(sea_state=2, components=8, horizontal="rpm",
                                                horizontal_config={"speed_m_s": 1.2})
    name, cfg = _platform("stewart:amplitude_scale=0.5", {"platform": {"stewart": {"horizontal": "eight"}}})
    assert cfg == StewartConfig(amplitude_scale=0.5, horizontal="eight")  # over the file's table
    assert _platform("ship:spectrum=jonswap:sea_state=3")[1].spectrum is Spectrum.JONSWAP
    with pytest.raises(ConfigError, match=r"unknown key 'platform.ship.sea_stat' \(valid keys"):
        _platform("ship:sea_stat=4")
    with pytest.raises(ConfigError, match="'sea_state' must be KEY=VALUE"):
        _platform("ship:sea_state")
    with pytest.raises(ConfigError, match="sea_state must be an integer"):
        _platform("ship:sea_state=four")
    assert dataclasses.asdict(_platform("rpm")[1]) == dataclasses.asdict(landing.plugins.motion_basic.RpmConfig())
    # the run folder's config.toml loads back to the same deck
    import tomllib

    from landing.tables import dump_toml

    cfg = load_run_config(REG, {}, {"platform": "ship:sea_state=2,spectrum=jonswap,horizontal=rpm,"
                                                "horizontal_config.speed_m_s=1.2"}, {})
    again = load_run_config(REG, tomllib.loads(dump_toml(cfg.to_toml_dict())), {}, {})
    assert again.component("platform") == cfg.component("platform")


def test_landing_run_platform_option_on_the_command_line():
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", "run", *args],
                              capture_output=True, text=True, timeout=120)

    ok = run("--platform", "ship:sea_state=2,components=8,horizontal=rpm", "--dry-run")
    assert ok.returncode == 0, ok.stderr
    assert "[platform.ship]\nsea_state = 2\n" in ok.stdout and "components = 8" in ok.stdout
    for args, match in ((("--platform", "ship:sea_state=4"), "above the fly zone's limit 2.00 m"),
                        (("--platform", "ship:sea_stat=4"), "unknown key 'platform.ship.sea_stat'")):
        bad = run(*args, "--dry-run")
        assert bad.returncode == 1 and match in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_an_evaluation_draws_sea_states_per_trial_on_the_simulated_vehicle():
    from landing import runs as runlib

    data = {"eval": {"randomize": {"motion": {"sea_state": {"integers": [2, 3]}}}}}
    cfg = load_run_config(REG, data, {"controller": "pi"}, {})
    ev = cfg.eval.__class__(trials=3, batch=3, noise="none", vehicle=cfg.vehicle, randomize=cfg.eval.randomize)
    ctrl = cfg.component("controller")[1]
    a = runlib.evaluate_controller(REG, cfg, "pi", ctrl, ["ship:sea_state=2"], ev, 7)
    draws = a["randomization"]["ship:sea_state=2"]["noiseless"]
    assert set(draws["motion.sea_state"]) <= {2.0, 3.0} and len(draws["motion.sea_state"]) == 3
    assert len(draws["success"]) == 3
    bad = load_run_config(REG, {"eval": {"randomize": {"motion": {"sea_state": {"integers": [2, 4]}}}}},
                          {"controller": "pi"}, {})
    ev = ev.__class__(trials=2, batch=2, noise="none", vehicle=bad.vehicle, randomize=bad.eval.randomize)
    with pytest.raises(ConfigError, match="sea state 4.*above the fly zone's limit"):
        runlib.evaluate_controller(REG, bad, "pi", ctrl, ["ship:sea_state=2"], ev, 7)
