"""The sensing chain (landing.vehicle.estimator): the Kalman filter against the truth on a known
trajectory and against its own covariance, the platform's motion capture, and the settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from landing.errors import ConfigError
from landing.types import PlatformState, VehicleState
from landing.vehicle.estimator import Estimator, SensingConfig
from landing.vehicle.simulated import VehicleConfig

RATE = 100.0


def _trajectory(t: float, n: int, phase: np.ndarray):
    """A vehicle circling (0.8 m radius, 1.5 rad/s) and climbing at 0.1 m/s: position, velocity."""
    w = 1.5
    pos = np.stack([0.8 * np.cos(w * t + phase), 0.8 * np.sin(w * t + phase), np.full(n, 2.0 + 0.1 * t)], axis=1)
    vel = np.stack([-0.8 * w * np.sin(w * t + phase), 0.8 * w * np.cos(w * t + phase), np.full(n, 0.1)], axis=1)
    return pos, vel


def _run(config: SensingConfig, n: int = 100, seconds: float = 40.0, seed: int = 1):
    est = Estimator(config, n, RATE, 9.8, np.random.default_rng(seed))
    phase = np.linspace(0, 2 * np.pi, n, endpoint=False)
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    plat = PlatformState(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))
    p0, _ = _trajectory(0.0, n, phase)
    est.reset(np.ones(n, dtype=bool), VehicleState(p0, quat, _trajectory(0.0, n, phase)[1], np.zeros((n, 3))), plat)
    errs_p, errs_v, sig_p, sig_v, bias_err = [], [], [], [], []
    for k in range(1, int(seconds * RATE)):
        pos, vel = _trajectory(k / RATE, n, phase)
        v_est, _ = est.step(VehicleState(pos, quat, vel, np.zeros((n, 3))), plat)
        if k > 10 * RATE:  # after 10 s: the filter has converged
            errs_p.append(v_est.position_m - pos)
            errs_v.append(v_est.velocity_m_s - vel)
            sig_p.append(np.sqrt(est.cov[:, 0, 0]))
            sig_v.append(np.sqrt(est.cov[:, 1, 1]))
    bias_err = est.bias_m_s2 - est.true_bias_m_s2
    return np.array(errs_p), np.array(errs_v), np.array(sig_p), np.array(sig_v), bias_err


def test_the_filter_tracks_a_known_trajectory_within_its_own_covariance():
    cfg = SensingConfig(estimator="kf", accel_bias_m_s2=0.1)
    ep, ev, sp, sv, eb = _run(cfg)
    rms_p, rms_v = math.sqrt((ep ** 2).mean()), math.sqrt((ev ** 2).mean())
    # what a 10 Hz fix of 1 cm and a 0.35 m/s^2 accelerometer give: about a centimetre and 5 cm/s
    assert rms_p < 0.015 and rms_v < 0.08, (rms_p, rms_v)
    # consistent: the errors are the size the filter's covariance says (within 15 %)
    assert rms_p == pytest.approx(math.sqrt((sp ** 2).mean()), rel=0.15)
    assert rms_v == pytest.approx(math.sqrt((sv ** 2).mean()), rel=0.15)
    assert abs(ep.mean()) < 0.1 * rms_p and abs(ev.mean()) < 0.1 * rms_v  # no bias left in the estimate
    assert math.sqrt((eb ** 2).mean()) < 0.5 * 0.1  # the accelerometer bias learnt to half its spread
    # what the fixes correct: with (almost) all of them lost the same IMU drifts by metres
    ep_dr, *_ = _run(SensingConfig(estimator="kf", fix_drop_probability=0.9999, accel_bias_m_s2=0.1))
    assert math.sqrt((ep_dr ** 2).mean()) > 1.0


def test_an_episode_that_starts_in_flight_starts_from_its_true_velocity():
    """A reset in flight (a caller's episode that starts moving): the estimate starts at the
    true state, so its first second is as good as the converged filter's, not a filter sure of
    a velocity of 0 while the vehicle flies at 1.2 m/s."""
    n = 50
    est = Estimator(SensingConfig(estimator="kf"), n, RATE, 9.8, np.random.default_rng(3))
    phase = np.linspace(0, 2 * np.pi, n, endpoint=False)
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    plat = PlatformState(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))
    pos, vel = _trajectory(0.0, n, phase)
    est.reset(np.ones(n, dtype=bool), VehicleState(pos, quat, vel, np.zeros((n, 3))), plat)
    worst = 0.0
    for k in range(1, int(RATE)):
        pos, vel = _trajectory(k / RATE, n, phase)
        v_est, _ = est.step(VehicleState(pos, quat, vel, np.zeros((n, 3))), plat)
        worst = max(worst, float(np.abs(v_est.velocity_m_s - vel).max()))
    assert worst < 0.3, worst  # the converged filter's 5 cm/s rms; a start at 0 is 1.2 m/s off


def test_a_delayed_fix_is_fused_against_the_estimate_of_its_time():
    ep0, *_ = _run(SensingConfig(estimator="kf"))
    ep1, *_ = _run(SensingConfig(estimator="kf", fix_delay_s=0.1))
    rms0, rms1 = math.sqrt((ep0 ** 2).mean()), math.sqrt((ep1 ** 2).mean())
    # a 0.1 s old fix compared with the current estimate would be 0.1 s x 1.2 m/s = 12 cm off on
    # this circle; compared with the estimate of its time it costs a few millimetres
    assert rms1 < rms0 + 0.01 and abs(ep1.mean()) < 0.1 * rms1, (rms0, rms1)


def test_the_platform_velocity_is_motion_capture_through_the_10_hz_low_pass():
    n, dt, sigma = 200, 1 / RATE, 0.002
    est = Estimator(SensingConfig(estimator="kf", platform_noise_m=sigma), n, RATE, 9.8, np.random.default_rng(2))
    vs = VehicleState(np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    v_true = np.array([1.6, 0.0, 0.0])
    plat = lambda t: PlatformState(np.tile(v_true * t, (n, 1)), np.tile(v_true, (n, 1)), np.zeros((n, 3)))  # noqa: E731
    est.reset(np.ones(n, dtype=bool), vs, plat(0.0))
    got = []
    for k in range(1, 500):
        _, p = est.step(vs, plat(k * dt))
        if k > 100:
            got.append(p.velocity_m_s[:, 0])
    got = np.array(got)
    a = 1 - math.exp(-2 * math.pi * 10.0 * dt)
    # differenced white position noise through the first-order low-pass: var = sigma^2 a^2 / dt^2 * 2 / (2 - a)
    expected_std = sigma * a / dt * math.sqrt(2 / (2 - a))
    assert abs(got.mean() - 1.6) < 0.01
    assert got.std() == pytest.approx(expected_std, rel=0.1), (got.std(), expected_std)


def test_sensing_settings_are_one_line_errors_naming_the_field():
    with pytest.raises(ConfigError, match="sensing.fix_rate_hz = 30 must divide the sensing rate 100 Hz"):
        VehicleConfig(sensing=SensingConfig(estimator="kf", fix_rate_hz=30.0))
    with pytest.raises(ConfigError, match="sensing.fix_rate_hz = 200 is above the sensing rate 100 Hz"):
        VehicleConfig(sensing=SensingConfig(estimator="kf", fix_rate_hz=200.0))
    with pytest.raises(ConfigError, match=r"sensing.fix_noise_m = -0.1 must be a number in \[0, 100\]"):
        SensingConfig(estimator="kf", fix_noise_m=-0.1)
    with pytest.raises(ConfigError, match="sensing.fix_delay_s = 0.015 must be a whole number of sensing ticks"):
        VehicleConfig(sensing=SensingConfig(estimator="kf", fix_delay_s=0.015))
    with pytest.raises(ConfigError, match="'kf'"):
        SensingConfig(estimator="ekf2")


def test_the_controller_flies_on_the_estimate_and_the_record_says_so(tmp_path):
    """``[vehicle.sensing]`` in an eval config: the PI reads the filter's estimate (a 0.3 m fix
    noise moves its touchdowns off the centre, where the true state lands it within centimetres),
    and the results' conditions record the sensing chain that flew."""
    import json
    import subprocess
    import sys

    def evaluate(toml: str) -> dict:
        (tmp_path / "c.toml").write_text(toml)
        out = subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", "eval", "--controller",
                              "pi", "--scenarios", "static", "--trials", "6", "--noise", "none", "--json",
                              "--config", str(tmp_path / "c.toml")], capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    truth = evaluate("")
    sensed = evaluate('[vehicle.sensing]\nestimator = "kf"\nfix_noise_m = 0.3\n')
    err = lambda d: d["metrics"]["static"]["noiseless"]["median_touchdown_error_m"]  # noqa: E731
    assert err(truth) < 0.02 and err(sensed) > 0.05, (err(truth), err(sensed))
    assert sensed["conditions"]["vehicle"]["sensing"]["fix_noise_m"] == 0.3
    assert truth["conditions"]["vehicle"]["sensing"]["estimator"] == "none"


def test_the_real_flight_suite_flies_the_paper_experiment_and_prints_its_results_beside(tmp_path):
    import json
    import subprocess
    import sys

    def landing(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", *args],
                              capture_output=True, text=True, timeout=900)

    out = landing("eval", "--case", "hardware-rpm0.4", "--controller", "pi", "--suite", "real-flight", "--trials", "2",
                  "--json")
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert set(res["success_rate"]) == {"real-static", "real-rpm0.2", "real-rpm0.4"}
    assert set(res["success_rate"]["real-static"]) == {"noiseless"}  # the sensing chain is the noise
    scen = res["scenarios"]["real-rpm0.4"]
    assert scen["start_height_m"] == 2.17 and scen["vehicle"]["sensing"]["estimator"] == "kf"
    assert scen["vehicle"]["true_body"] == {"mass_kg": 0.72, "arm_length_m": 0.14}
    assert res["reference"]["cells"]["real-rpm0.2"]["agent"] == {"success": 0.68, "trials": 25}
    table = landing("eval", "--case", "hardware-rpm0.4", "--controller", "pi", "--suite", "real-flight", "--trials",
                    "1", "--scenarios", "real-static")
    assert table.returncode == 0 and "96 (23 trials)" in table.stdout and "100 (25 trials)" in table.stdout
    wrong = landing("eval", "--controller", "pi", "--suite", "real-flight", "--trials", "1")
    assert wrong.returncode != 0 and "pass --case hardware-rpm0.4" in wrong.stderr
    assert len(wrong.stderr.strip().splitlines()) == 1


def test_a_scenario_start_height_is_where_its_trials_start():
    from landing.case import get_case
    from landing.registry import build_registry
    from landing.scenarios import scenario_from_table

    reg, case = build_registry(), get_case("hardware-rpm0.4")
    scen = scenario_from_table(reg, case, {"name": "low", "motion": "static", "start_height_m": 1.5}, 0)
    assert scen.start_height_m == 1.5 and scen.to_json()["start_height_m"] == 1.5
    with pytest.raises(ConfigError, match="start_height_m = 0.05 must be a height"):
        scenario_from_table(reg, case, {"name": "low", "motion": "static", "start_height_m": 0.05}, 0)
