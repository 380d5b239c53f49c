"""Platform motions the paper never trained on: ``orbit``, ``stopgo``, ``wander``.

The held-out yardstick of the robustness work (docs/RESULTS.md): a curved path (``orbit``), an
accelerating, cruising, braking and stopping shuttle (``stopgo``), and a random smooth path
(``wander``, new per episode). All analytic and vectorised over N environments; positions of
the platform origin on the ground (z = 0), world frame ENU. Each environment draws its own
phase (and, for ``wander``, its own path) at every reset from its own stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import landing
from landing import ConfigError, PlatformState

__all__ = ["OrbitConfig", "StopGoConfig", "WanderConfig", "Orbit", "StopGo", "Wander"]


def _positive(owner: str, obj: object, *keys: str) -> None:
    for key in keys:
        v = getattr(obj, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"platform motion {owner}: {key} = {v!r} must be a finite number > 0")


@dataclass(frozen=True, kw_only=True)
class OrbitConfig:
    """A circle of ``radius_m`` about the origin at constant ``speed_m_s`` (counter-clockwise;
    a negative speed turns clockwise). The centripetal acceleration is v^2 / r."""

    radius_m: float = 1.5
    speed_m_s: float = 1.0

    def __post_init__(self) -> None:
        _positive("orbit", self, "radius_m")
        if not (isinstance(self.speed_m_s, (int, float)) and math.isfinite(self.speed_m_s)):
            raise ConfigError(f"platform motion orbit: speed_m_s = {self.speed_m_s!r} must be a finite number")


class Orbit:
    def __init__(self, config: OrbitConfig, n_envs: int) -> None:
        self.r, self.w = config.radius_m, config.speed_m_s / config.radius_m
        self.period_s = 2 * math.pi / abs(self.w) if self.w else 1.0
        self.phase_s = np.zeros(n_envs)

    def reset(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.phase_s[mask] = rng.uniform(0.0, self.period_s, int(mask.sum()))

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float) + self.phase_s
        c, s = np.cos(self.w * t), np.sin(self.w * t)
        z = np.zeros_like(t)
        r, w = self.r, self.w
        return PlatformState(np.stack([r * c, r * s, z], -1), np.stack([-r * w * s, r * w * c, z], -1),
                             np.stack([-r * w * w * c, -r * w * w * s, z], -1))


@dataclass(frozen=True, kw_only=True)
class StopGoConfig:
    """A shuttle between -half_length_m and +half_length_m along ``heading_deg``: accelerate at
    ``accel_m_s2`` to ``speed_m_s``, cruise, brake at the same rate, stand still ``stop_s``, return.
    The jumps of acceleration (0 -> +-a) are what a periodic motion never shows."""

    half_length_m: float = 2.0
    speed_m_s: float = 1.2
    accel_m_s2: float = 1.0
    stop_s: float = 2.0
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        _positive("stopgo", self, "half_length_m", "speed_m_s", "accel_m_s2")
        if not (isinstance(self.stop_s, (int, float)) and math.isfinite(self.stop_s) and self.stop_s >= 0):
            raise ConfigError(f"platform motion stopgo: stop_s = {self.stop_s!r} must be a finite number >= 0")
        if self.speed_m_s > math.sqrt(2 * self.half_length_m * self.accel_m_s2):  # speed^2 / accel: overflows
            raise ConfigError(f"platform motion stopgo: speed_m_s = {self.speed_m_s} cannot be reached within the "
                              f"leg of {2 * self.half_length_m:g} m at accel_m_s2 = {self.accel_m_s2} "
                              f"(need speed^2 / accel <= 2 half_length_m)")


class StopGo:
    def __init__(self, config: StopGoConfig, n_envs: int) -> None:
        c = config
        self.v, self.a, self.L, self.half = c.speed_m_s, c.accel_m_s2, 2 * c.half_length_m, c.half_length_m
        self.ta = self.v / self.a
        self.tc = (self.L - self.v * self.ta) / self.v
        self.td = c.stop_s
        self.leg_s = 2 * self.ta + self.tc + self.td
        h = math.radians(c.heading_deg)
        self.dir = np.array([math.cos(h), math.sin(h), 0.0])
        self.phase_s = np.zeros(n_envs)

    def reset(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.phase_s[mask] = rng.uniform(0.0, 2 * self.leg_s, int(mask.sum()))

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float) + self.phase_s
        leg = np.floor(t / self.leg_s)
        tau = t - leg * self.leg_s
        v, a, ta, tc = self.v, self.a, self.ta, self.tc
        t1, t2, t3 = ta, ta + tc, 2 * ta + tc
        s = np.where(tau < t1, 0.5 * a * tau ** 2,
                     np.where(tau < t2, 0.5 * a * ta ** 2 + v * (tau - t1),
                              np.where(tau < t3, self.L - 0.5 * a * (t3 - tau) ** 2, self.L)))
        ds = np.where(tau < t1, a * tau, np.where(tau < t2, v, np.where(tau < t3, a * (t3 - tau), 0.0)))
        dds = np.where(tau < t1, a, np.where(tau < t2, 0.0, np.where(tau < t3, -a, 0.0)))
        sign = np.where(leg % 2 == 0, 1.0, -1.0)  # even legs go out, odd legs come back
        x = sign * (s - self.half)
        return PlatformState(x[..., None] * self.dir, (sign * ds)[..., None] * self.dir,
                             (sign * dds)[..., None] * self.dir)


@dataclass(frozen=True, kw_only=True)
class WanderConfig:
    """A random smooth path, new every episode: x and y each a sum of ``components`` sinusoids
    with random frequencies in [min_period_s, max_period_s], amplitudes and phases, scaled so
    that |position| <= radius_m, speed <= max_speed_m_s and acceleration <= max_accel_m_s2 per
    axis (bounds, not targets: the draw's own scale decides how close it gets)."""

    radius_m: float = 2.0
    max_speed_m_s: float = 1.2
    max_accel_m_s2: float = 0.8
    min_period_s: float = 6.0
    max_period_s: float = 25.0
    components: int = 3

    def __post_init__(self) -> None:
        _positive("wander", self, "radius_m", "max_speed_m_s", "max_accel_m_s2", "min_period_s", "max_period_s")
        if self.min_period_s > self.max_period_s:
            raise ConfigError("platform motion wander: min_period_s must be <= max_period_s")
        if isinstance(self.components, bool) or not isinstance(self.components, int) or not 1 <= self.components <= 8:
            raise ConfigError(f"platform motion wander: components = {self.components!r} must be an integer in 1..8")


class Wander:
    def __init__(self, config: WanderConfig, n_envs: int) -> None:
        self.c, k = config, config.components
        self.amp = np.zeros((n_envs, 2, k))
        self.w = np.ones((n_envs, 2, k))
        self.ph = np.zeros((n_envs, 2, k))

    def reset(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        c, idx = self.c, np.flatnonzero(np.asarray(mask, dtype=bool))
        for i in idx:
            w = 2 * np.pi / rng.uniform(c.min_period_s, c.max_period_s, (2, c.components))
            share = rng.dirichlet(np.ones(c.components), 2)  # sum of amplitudes = radius per axis
            amp = c.radius_m * share
            speed, accel = (amp * w).sum(axis=1), (amp * w * w).sum(axis=1)
            scale = np.minimum(1.0, np.minimum(c.max_speed_m_s / speed, c.max_accel_m_s2 / accel))
            self.amp[i], self.w[i] = amp * scale[:, None], w
            self.ph[i] = rng.uniform(0.0, 2 * np.pi, (2, c.components))

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)[..., None, None]  # (..., N, 1, 1)
        arg = self.w * t + self.ph
        s, co = np.sin(arg), np.cos(arg)
        pos = (self.amp * s).sum(-1)
        vel = (self.amp * self.w * co).sum(-1)
        acc = -(self.amp * self.w * self.w * s).sum(-1)
        z = np.zeros(pos.shape[:-1] + (1,))
        return PlatformState(np.concatenate([pos, z], -1), np.concatenate([vel, z], -1), np.concatenate([acc, z], -1))


def make_orbit(config: OrbitConfig, *, n_envs: int, **_: object) -> Orbit:
    return Orbit(config, n_envs)


def make_stopgo(config: StopGoConfig, *, n_envs: int, **_: object) -> StopGo:
    return StopGo(config, n_envs)


def make_wander(config: WanderConfig, *, n_envs: int, **_: object) -> Wander:
    return Wander(config, n_envs)


@landing.hookimpl
def landing_register_platform_motions(register):  # type: ignore[no-untyped-def]
    register("orbit", OrbitConfig, make_orbit, summary="held out: circle about the origin, constant speed")
    register("stopgo", StopGoConfig, make_stopgo,
             summary="held out: shuttle that accelerates, cruises, brakes and stops")
    register("wander", WanderConfig, make_wander, summary="held out: random smooth path, new every episode")
