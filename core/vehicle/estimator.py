"""The sensing chain of a real vehicle (``[vehicle.sensing]``): a state estimator between the
physics and the controller, and a motion-capture model of the platform.

Layer: vehicle (imports the base modules only).

With ``estimator = "kf"`` the controller (through the observer, whose own noise, delay and
drop options still apply on top) and the v_z and yaw PIDs read

* the **vehicle's state from a Kalman filter** that fuses an accelerometer at the sensing tick
  (100 Hz: the mean acceleration over the tick, as a delta-velocity IMU delivers it, plus white
  noise ``accel_noise_m_s2`` and a constant bias drawn per episode with std
  ``accel_bias_m_s2``) with position fixes at ``fix_rate_hz`` (the paper: 10 Hz, Vicon fed to
  the flight controller as GPS) carrying white noise ``fix_noise_m``, a latency of
  ``fix_delay_s`` and drops (``fix_drop_probability``). Per axis the filter's state is
  position, velocity and accelerometer bias (x = [p, v, b], the structure of the velocity and
  position states and the delta-velocity bias of PX4's EKF2), predicted with the measured
  acceleration at every tick and corrected at every fix that arrives; a delayed fix is compared
  with the estimate of the time it was taken (a ring of past estimates) and the correction
  applied to the current state. The attitude is taken as known: the filter works in the world
  frame (the attitude error of a flight controller's EKF, a degree or less, is not modelled).
* the **platform's state from motion capture**: its position sampled at every tick with noise
  ``platform_noise_m``, its velocity the finite difference of those positions through a
  first-order low-pass at ``platform_velocity_cutoff_hz`` (the paper: Vicon, low-pass filtered
  at 10 Hz because of vibration), its acceleration unobserved (0).

The filter's noise settings are the truth's (a matched filter), so its covariance is the error
it should have: ``tests/test_estimator.py`` checks the errors against the truth and against
the filter's own covariance. ``estimator = "none"`` (default): the observer reads the true
state, as in the paper's simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..types import PlatformState, VehicleState

__all__ = ["ESTIMATORS", "Estimator", "SensingConfig"]

ESTIMATORS = ("none", "kf")


@dataclass(frozen=True, kw_only=True)
class SensingConfig:
    """``[vehicle.sensing]``: the estimator and the platform's motion capture (module docstring).

    Attributes:
        estimator: ``"none"`` (the true state, the paper's simulation) or ``"kf"``.
        accel_noise_m_s2: std of the accelerometer's white noise per sensing tick (PX4's
            EKF2_ACC_NOISE default, 0.35 m/s^2).
        accel_bias_m_s2: std of the accelerometer's constant bias per axis, drawn per episode.
        accel_bias_walk_m_s3: the filter's bias random walk (process noise of b per sqrt(s)).
        fix_rate_hz: position fixes per second; must divide the sensing rate.
        fix_noise_m: std of a fix's white noise per axis.
        fix_delay_s: a fix's latency (a whole number of sensing ticks).
        fix_drop_probability: chance that a fix is lost, in [0, 1).
        platform_noise_m: std of the motion capture's position noise per axis.
        platform_velocity_cutoff_hz: cutoff of the platform velocity's first-order low-pass.
    """

    estimator: str = "none"
    accel_noise_m_s2: float = 0.35
    accel_bias_m_s2: float = 0.05
    accel_bias_walk_m_s3: float = 0.003
    fix_rate_hz: float = 10.0
    fix_noise_m: float = 0.01
    fix_delay_s: float = 0.0
    fix_drop_probability: float = 0.0
    platform_noise_m: float = 0.002
    platform_velocity_cutoff_hz: float = 10.0

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ConfigError(f"sensing.estimator = {self.estimator!r} is not an estimator; use one of "
                              f"{', '.join(repr(e) for e in ESTIMATORS)}")
        for key in ("accel_noise_m_s2", "accel_bias_m_s2", "accel_bias_walk_m_s3", "fix_noise_m", "fix_delay_s",
                    "platform_noise_m"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v <= 100):
                raise ConfigError(f"sensing.{key} = {v!r} must be a number in [0, 100]")
        for key in ("fix_rate_hz", "platform_velocity_cutoff_hz"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 < v <= 1e4):
                raise ConfigError(f"sensing.{key} = {v!r} must be a number of Hz in (0, 1e4]")
        if not (isinstance(self.fix_drop_probability, (int, float)) and 0 <= self.fix_drop_probability < 1):
            raise ConfigError(f"sensing.fix_drop_probability = {self.fix_drop_probability!r} must be in [0, 1)")
        if self.estimator == "kf" and self.fix_noise_m <= 0:
            raise ConfigError("sensing.fix_noise_m = 0: a Kalman filter needs a fix noise > 0 (e.g. 0.01 m)")

    @property
    def active(self) -> bool:
        return self.estimator != "none"

    def check_rates(self, sensing_rate_hz: float) -> None:
        """The fix rate and delay against the sensing tick: a one-line error naming the field."""
        if self.fix_rate_hz > sensing_rate_hz:
            raise ConfigError(f"sensing.fix_rate_hz = {self.fix_rate_hz:g} is above the sensing rate "
                              f"{sensing_rate_hz:g} Hz (the IMU's); lower it")
        every = sensing_rate_hz / self.fix_rate_hz
        if abs(every - round(every)) > 1e-9:
            raise ConfigError(f"sensing.fix_rate_hz = {self.fix_rate_hz:g} must divide the sensing rate "
                              f"{sensing_rate_hz:g} Hz (e.g. 10, 20, 25, 50)")
        ticks = self.fix_delay_s * sensing_rate_hz
        if abs(ticks - round(ticks)) > 1e-6:
            raise ConfigError(f"sensing.fix_delay_s = {self.fix_delay_s:g} must be a whole number of sensing ticks "
                              f"(1/{sensing_rate_hz:g} s)")
        if round(ticks) > 1000:
            raise ConfigError(f"sensing.fix_delay_s = {self.fix_delay_s:g} is more than 1000 sensing ticks")


class Estimator:
    """The sensing chain for N environments (module docstring), stepped at every sensing tick.

    Args:
        config: the ``[vehicle.sensing]`` settings (``estimator = "kf"``).
        n_envs: N.
        sensing_rate_hz: the tick rate (the IMU's).
        gravity_m_s2: what the accelerometer's specific force is corrected by.
        rng: the noise and bias draws.
    """

    def __init__(self, config: SensingConfig, n_envs: int, sensing_rate_hz: float, gravity_m_s2: float,
                 rng: np.random.Generator) -> None:
        config.check_rates(sensing_rate_hz)
        self.config, self.n, self.rng = config, n_envs, rng
        self.dt = 1.0 / sensing_rate_hz
        self.gravity_m_s2 = float(gravity_m_s2)
        self.fix_every = int(round(sensing_rate_hz / config.fix_rate_hz))
        self.delay_ticks = int(round(config.fix_delay_s * sensing_rate_hz))
        n = n_envs
        self.position_m = np.zeros((n, 3))  # the vehicle's estimate
        self.velocity_m_s = np.zeros((n, 3))
        self.bias_m_s2 = np.zeros((n, 3))
        self.cov = np.zeros((n, 3, 3))  # per env, the same for the three axes
        self.true_bias_m_s2 = np.zeros((n, 3))
        self._prev_true_v = np.zeros((n, 3))
        self._ticks = np.zeros(n, dtype=np.int64)
        cap = self.delay_ticks + 1
        self._hist_est = np.zeros((cap, n, 3))  # past estimates and true positions, for delayed fixes
        self._hist_true = np.zeros((cap, n, 3))
        self.platform_position_m = np.zeros((n, 3))
        self.platform_velocity_m_s = np.zeros((n, 3))
        self._plat_prev = np.zeros((n, 3))
        self._fresh = np.ones(n, dtype=bool)
        dt = self.dt
        self._F = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
        g = np.array([0.5 * dt * dt, dt, 0.0])
        self._Q = np.outer(g, g) * config.accel_noise_m_s2 ** 2 + np.diag([0.0, 0.0, config.accel_bias_walk_m_s3 ** 2 * dt])
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * config.platform_velocity_cutoff_hz * dt)

    def reset(self, mask: np.ndarray, vehicle: VehicleState, platform: PlatformState) -> None:
        """New episodes: the filter has converged on the state the episode starts in (estimate =
        truth, position and velocity; the loops here start every episode at rest, a caller may
        not; the bias unknown), a new accelerometer bias."""
        mask = np.asarray(mask, dtype=bool)
        k = int(mask.sum())
        if not k:
            return
        c = self.config
        self.position_m[mask] = vehicle.position_m[mask]
        self.velocity_m_s[mask] = vehicle.velocity_m_s[mask]
        self.bias_m_s2[mask] = 0.0
        self.cov[mask] = np.diag([c.fix_noise_m ** 2, 0.01 ** 2, max(c.accel_bias_m_s2, 1e-6) ** 2])
        self.true_bias_m_s2[mask] = self.rng.normal(0.0, c.accel_bias_m_s2, (k, 3)) if c.accel_bias_m_s2 else 0.0
        self._prev_true_v[mask] = vehicle.velocity_m_s[mask]
        self._ticks[mask] = 0
        self._hist_est[:, mask] = vehicle.position_m[mask]
        self._hist_true[:, mask] = vehicle.position_m[mask]
        self.platform_position_m[mask] = platform.position_m[mask]
        self.platform_velocity_m_s[mask] = platform.velocity_m_s[mask]
        self._plat_prev[mask] = platform.position_m[mask]
        self._fresh[mask] = False

    def step(self, vehicle: VehicleState, platform: PlatformState) -> tuple[VehicleState, PlatformState]:
        """One sensing tick from the true states: the estimated vehicle and platform states."""
        c, n, dt = self.config, self.n, self.dt
        if self._fresh.any():  # never reset (a bare vehicle): start from the truth
            self.reset(self._fresh.copy(), vehicle, platform)
        # the IMU: mean acceleration over the tick (delta velocity), noise and bias
        accel = (vehicle.velocity_m_s - self._prev_true_v) / dt
        self._prev_true_v[:] = vehicle.velocity_m_s
        measured = accel + self.true_bias_m_s2
        if c.accel_noise_m_s2:
            measured = measured + self.rng.normal(0.0, c.accel_noise_m_s2, (n, 3))
        a = measured - self.bias_m_s2
        self.position_m += self.velocity_m_s * dt + 0.5 * a * dt * dt
        self.velocity_m_s += a * dt
        F = self._F
        self.cov = F @ self.cov @ F.T + self._Q
        # the position fix of the time delay_ticks ago, on the fix schedule
        cap = self._hist_est.shape[0]
        slot = self._ticks % cap
        rows = np.arange(n)
        self._hist_est[slot, rows] = self.position_m
        self._hist_true[slot, rows] = vehicle.position_m
        due = (self._ticks % self.fix_every == 0) & (self._ticks >= self.delay_ticks)
        if c.fix_drop_probability:
            due &= self.rng.random(n) >= c.fix_drop_probability
        if due.any():
            then = (self._ticks - self.delay_ticks) % cap
            z = self._hist_true[then, rows] + self.rng.normal(0.0, c.fix_noise_m, (n, 3))
            innov = z - self._hist_est[then, rows]
            P = self.cov[due]
            s = P[:, 0, 0] + c.fix_noise_m ** 2
            gain = P[:, :, 0] / s[:, None]  # (k, 3): for p, v, b
            self.position_m[due] += gain[:, 0:1] * innov[due]
            self.velocity_m_s[due] += gain[:, 1:2] * innov[due]
            self.bias_m_s2[due] += gain[:, 2:3] * innov[due]
            self.cov[due] = P - gain[:, :, None] * P[:, 0:1, :]
            self._hist_est[:, due] += (gain[:, 0:1] * innov[due])[None]  # the ring follows the correction
        self._ticks += 1
        # the platform: motion capture at every tick, velocity low-passed
        meas = platform.position_m + (self.rng.normal(0.0, c.platform_noise_m, (n, 3)) if c.platform_noise_m else 0.0)
        raw_v = (meas - self._plat_prev) / dt
        self._plat_prev[:] = meas
        self.platform_position_m[:] = meas
        self.platform_velocity_m_s += self._alpha * (raw_v - self.platform_velocity_m_s)
        est_v = VehicleState(self.position_m.copy(), vehicle.quaternion_wxyz, self.velocity_m_s.copy(),
                             vehicle.angular_velocity_rad_s)
        est_p = PlatformState(self.platform_position_m.copy(), self.platform_velocity_m_s.copy(), np.zeros((n, 3)))
        return est_v, est_p
