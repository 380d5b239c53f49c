"""The observer: relative state of the platform w.r.t. the vehicle, at the sensing rate.

METHOD.md 1.1-1.2: relative position and velocity are platform minus vehicle rotated into the
stability frame (vehicle yaw only); the platform position is its origin on the ground, so
p_z = -altitude. The relative acceleration is a 0.3 Hz first-order low-pass (exponential
discretisation) of the backward-difference derivative of the (possibly noisy) relative
velocity. Timing is explicit: a sample is taken at every sensing tick (100 Hz), optionally
dropped (rate drops) and delivered ``delay_samples`` ticks late (latency).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numba
import numpy as np

from ..errors import ConfigError
from ..types import PlatformState, RelativeState, VehicleState

DECK_FIELDS = 4  # deck_observation's columns: normal closing speed, roll, pitch, heave

__all__ = ["FilterReset", "ObserverConfig", "Observer", "relative_state", "deck_observation"]


class FilterReset(enum.Enum):
    """How the acceleration filter restarts at an episode reset (METHOD.md 1.2, A12).

    ORIGINAL: the authors' order. The filter runs on through the teleport of the reset (the
        jump from the previous episode's relative velocity enters it), and the reset signal,
        sent at the end of the environment reset when the first observation s_0 has been read,
        forces the next velocity sample to 0 and clears the filter: the estimate then spikes by
        ~1.87 x the relative velocity and decays with 0.53 s during the first agent steps.
    AT_PLACEMENT: the same zeroing, applied when the vehicle is placed (before the settle), so
        the spike has partly decayed by s_0.
    CLEAN: a = 0 and v_prev = the first real sample after placement: no spike (A12's advice).
    """

    ORIGINAL = "original"
    AT_PLACEMENT = "at-placement"
    CLEAN = "clean"


@dataclass(frozen=True, kw_only=True)
class ObserverConfig:
    """Observation pipeline settings.

    Attributes:
        accel_cutoff_hz: cutoff of the acceleration low-pass (paper: 0.3 Hz).
        filter_reset: acceleration-filter reset at episode start (original artefact by default,
            FINDINGS.md: it moves success rates by several points).
        noise_position_m, noise_velocity_m_s: std of zero-mean Gaussian noise added to every
            relative position / velocity sample (paper's noisy runs: 0.1 m, 0.25 m/s).
        noise_vertical: add the noise to the z axis too. Off by default: the RL stack's v_z PID
            reads noise-free data (METHOD.md 8.2), and with this off a controller's own vertical
            loop (the cascaded PI) is evaluated under the same condition.
        delay_samples: extra sensing ticks between sampling and delivery (latency).
        drop_probability: chance that a sensing tick produces no sample (rate drops; the real
            flights saw ~60 Hz of 100 Hz, i.e. 0.4).
        drop_burst_probability, burst_mean_s, burst_gap_mean_s: bursts of drops (a
            Gilbert-Elliott link): the link alternates between a clear state (drops at
            ``drop_probability``) and bursts (drops at ``drop_burst_probability``), with
            exponentially distributed durations of mean ``burst_mean_s`` and
            ``burst_gap_mean_s``; each episode starts in a burst with the stationary chance
            burst_mean / (burst_mean + burst_gap). The paper's real flights: 100 Hz state
            messages fell to about 60 Hz in 58-81 % of the trials, i.e. per trial, not evenly
            thinned (``drop_burst_probability = 0.4``, ``burst_mean_s = 120``,
            ``burst_gap_mean_s = 60``: two thirds of the time in bursts, both longer than a
            trial, so about 60 % of 15 s trials run near 60 Hz and a quarter at 100 Hz).
            0 (default): no bursts.
        sample_every: deliver one sample every k sensing ticks (k = 2: 50 Hz sensing at the
            100 Hz tick; the v_z and yaw PIDs keep the tick rate).
        average_samples: what the controller reads (:attr:`Observer.observed`) is the mean of
            the last k delivered observations: velocity averaged, position averaged and advanced
            by the mean velocity over the mean age (exact for a constant relative velocity, so
            noise-free observations of smooth motion pass almost unchanged; i.i.d. noise shrinks
            by sqrt(k), the velocity lags by (k - 1) / 2 ticks). 1: off (the paper).
    """

    accel_cutoff_hz: float = 0.3
    filter_reset: FilterReset = FilterReset.ORIGINAL
    noise_position_m: float = 0.0
    noise_velocity_m_s: float = 0.0
    noise_vertical: bool = False
    delay_samples: int = 0
    drop_probability: float = 0.0
    drop_burst_probability: float = 0.0
    burst_mean_s: float = 10.0
    burst_gap_mean_s: float = 5.0
    sample_every: int = 1
    average_samples: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.average_samples, int) and not isinstance(self.average_samples, bool)
                and 1 <= self.average_samples <= 100):
            raise ConfigError(f"observer: average_samples = {self.average_samples!r} must be an integer in [1, 100]")
        if not (isinstance(self.sample_every, int) and not isinstance(self.sample_every, bool)
                and self.sample_every >= 1):
            raise ConfigError(f"observer: sample_every = {self.sample_every!r} must be an integer >= 1")
        if not self.accel_cutoff_hz > 0:
            raise ConfigError(f"observer: accel_cutoff_hz = {self.accel_cutoff_hz} must be > 0")
        if self.noise_position_m < 0 or self.noise_velocity_m_s < 0:
            raise ConfigError("observer: noise_position_m and noise_velocity_m_s must be >= 0")
        if not (isinstance(self.delay_samples, int) and self.delay_samples >= 0):
            raise ConfigError(f"observer: delay_samples = {self.delay_samples!r} must be an integer >= 0")
        if not (0.0 <= self.drop_probability < 1.0):
            raise ConfigError(f"observer: drop_probability = {self.drop_probability} must be in [0, 1)")
        if not (0.0 <= self.drop_burst_probability < 1.0):
            raise ConfigError(f"observer: drop_burst_probability = {self.drop_burst_probability} must be in [0, 1)")
        for key in ("burst_mean_s", "burst_gap_mean_s"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0.0 < v <= 1e6):
                raise ConfigError(f"observer: {key} = {v!r} must be a number of seconds in (0, 1e6]")

    @property
    def bursty(self) -> bool:
        return self.drop_burst_probability > 0

    @property
    def noisy(self) -> bool:
        return self.noise_position_m > 0 or self.noise_velocity_m_s > 0


PAPER_NOISE = {"noise_position_m": 0.1, "noise_velocity_m_s": 0.25}
#: the settings an observer keeps per environment (randomization draws them per episode)
PER_ENV = ("noise_position_m", "noise_velocity_m_s", "delay_samples", "drop_probability", "sample_every")
_FLOAT = {"noise_position_m", "noise_velocity_m_s", "drop_probability"}


@numba.njit(cache=True)
def _relative_kernel(veh_pos, veh_quat, veh_vel, plat_pos, plat_vel, out_p, out_v, out_yaw):
    for i in range(veh_pos.shape[0]):
        w, x, y, z = veh_quat[i, 0], veh_quat[i, 1], veh_quat[i, 2], veh_quat[i, 3]
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = plat_pos[i, 0] - veh_pos[i, 0], plat_pos[i, 1] - veh_pos[i, 1]
        out_p[i, 0] = c * dx + s * dy
        out_p[i, 1] = -s * dx + c * dy
        out_p[i, 2] = plat_pos[i, 2] - veh_pos[i, 2]
        dvx, dvy = plat_vel[i, 0] - veh_vel[i, 0], plat_vel[i, 1] - veh_vel[i, 1]
        out_v[i, 0] = c * dvx + s * dvy
        out_v[i, 1] = -s * dvx + c * dvy
        out_v[i, 2] = plat_vel[i, 2] - veh_vel[i, 2]
        out_yaw[i] = yaw  # the platform does not rotate: psi_rel = psi_uav - 0


def relative_state(vehicle: VehicleState, platform: PlatformState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, yaw): platform minus vehicle in the stability frame, (N,3), (N,3), (N,)."""
    n = vehicle.position_m.shape[0]
    p, v, yaw = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    _relative_kernel(np.ascontiguousarray(vehicle.position_m), np.ascontiguousarray(vehicle.quaternion_wxyz),
                     np.ascontiguousarray(vehicle.velocity_m_s), np.ascontiguousarray(platform.position_m),
                     np.ascontiguousarray(platform.velocity_m_s), p, v, yaw)
    return p, v, yaw


def deck_observation(vehicle: VehicleState, platform: PlatformState, top_height_m: float,
                     half_edge_m: float) -> np.ndarray:
    """(N, 4) what the observer adds for a tilted deck: the relative velocity along the deck's
    normal (deck minus vehicle, the deck's material point under the vehicle: positive when the
    vehicle closes on it) and the deck's roll and pitch seen from the stability frame (the
    vehicle's yaw): the rotations about its x, then its y axis, ``Ry(pitch) Rx(roll)``, that
    turn its vertical into the deck's normal (so they do not depend on the deck's own yaw), and
    the deck's own vertical velocity (its heave, world frame: what a ship's motion reference unit
    sends the vehicle, the signal a landing-period indicator is computed from)."""
    from ..deck import vehicle_in_deck_frame
    from ..rotation import yaw_of

    _, _, rel_v_d = vehicle_in_deck_frame(platform, vehicle.position_m, vehicle.quaternion_wxyz,
                                          vehicle.velocity_m_s, top_height_m, half_edge_m)
    yaw = yaw_of(np.asarray(vehicle.quaternion_wxyz, dtype=float))
    q = np.asarray(platform.attitude_wxyz(), dtype=float)
    w, x, y, z = (q[:, k] / np.sqrt(np.sum(q * q, axis=1)) for k in range(4))
    n0, n1, n2 = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)  # R e_z, the normal
    c, s = np.cos(yaw), np.sin(yaw)
    nx, ny = c * n0 + s * n1, -s * n0 + c * n1  # the normal in the stability frame
    roll = np.arcsin(np.clip(-ny, -1.0, 1.0))
    pitch = np.arctan2(nx, n2)
    heave = np.asarray(platform.velocity_m_s, dtype=float)[:, 2]
    return np.stack([rel_v_d[:, 2], roll, pitch, heave], axis=1)


@numba.njit(cache=True)
def _filter_kernel(v, valid, t, prev_v, prev_t, accel, zero_next, cutoff_rad_s):
    for i in range(v.shape[0]):
        if not valid[i]:
            continue
        if zero_next[i] == 1:  # original artefact: this sample is replaced by 0
            for k in range(3):
                v[i, k] = 0.0
                accel[i, k] = 0.0
                prev_v[i, k] = 0.0
            prev_t[i] = t[i]
            zero_next[i] = 0
            continue
        if zero_next[i] == 2:  # clean: start from the first real sample
            for k in range(3):
                accel[i, k] = 0.0
                prev_v[i, k] = v[i, k]
            prev_t[i] = t[i]
            zero_next[i] = 0
            continue
        dt = t[i] - prev_t[i]
        if dt <= 0.0:
            continue
        alpha = math.exp(-cutoff_rad_s * dt)
        for k in range(3):
            accel[i, k] = alpha * accel[i, k] + (1.0 - alpha) * (v[i, k] - prev_v[i, k]) / dt
            prev_v[i, k] = v[i, k]
        prev_t[i] = t[i]


class Observer:
    """Relative-state observer of N environments (see module docstring)."""

    def __init__(self, config: ObserverConfig, n_envs: int, rng: np.random.Generator) -> None:
        self.config, self.n, self.rng = config, n_envs, rng
        self._cutoff = 2.0 * math.pi * config.accel_cutoff_hz
        self._prev_v = np.zeros((n_envs, 3))
        self._prev_t = np.zeros(n_envs)
        self._accel = np.zeros((n_envs, 3))
        self._zero_next = np.zeros(n_envs, dtype=np.int64)
        # the delay line: the last samples (a ring, newest at ring_i[0]; ring_i[1] of them count,
        # at most max delay + 1), shared by the Python tick and the fused loop's compiled one
        self._ring_i = np.array([-1, 0], dtype=np.int64)
        self._ring: tuple[np.ndarray, ...] = ()
        self._reserved_delay = 0  # room kept for delays a randomization may draw (reserve_delay)
        self.latest = RelativeState(np.zeros((n_envs, 3)), np.zeros((n_envs, 3)), np.zeros((n_envs, 3)),
                                    np.zeros(n_envs), np.zeros(n_envs))
        self.samples_taken = np.zeros(n_envs, dtype=np.int64)
        self._all_valid = np.ones(n_envs, dtype=np.bool_)
        # per-environment settings (randomization may change them per episode)
        self._params = {name: np.full(n_envs, getattr(config, name), dtype=float if name in _FLOAT else np.int64)
                        for name in PER_ENV}
        self._ticks = np.zeros(n_envs, dtype=np.int64)
        self.in_burst = np.zeros(n_envs, dtype=np.bool_)  # the link's state (drop bursts)
        self._burst_t = np.full(n_envs, np.nan)  # time of the link's last tick
        k = config.average_samples
        #: what a controller reads: ``latest``, or its moving average (``average_samples``)
        self.observed = self.latest if k == 1 else RelativeState(
            np.zeros((n_envs, 3)), np.zeros((n_envs, 3)), np.zeros((n_envs, 3)), np.zeros(n_envs), np.zeros(n_envs))
        self._hist = (np.zeros((k, n_envs, 3)), np.zeros((k, n_envs, 3)), np.zeros((k, n_envs)))
        self._hist_next, self._hist_n = 0, np.zeros(n_envs, dtype=np.int64)
        self._refresh()

    def _refresh(self) -> None:
        p = self._params
        #: no noise, drops or decimation (delay allowed): the compiled tick's path
        self._compiled = self.config.average_samples == 1 and not self.config.bursty and not (
            p["noise_position_m"].any() or p["noise_velocity_m_s"].any() or p["drop_probability"].any()
            or (p["sample_every"] != 1).any())
        #: ... and no delay either: samples go straight into ``latest``, the delay line rests
        self._plain = self._compiled and not p["delay_samples"].any()
        self._max_delay = int(p["delay_samples"].max())
        cap = max(self._max_delay, self._reserved_delay) + 1
        if not self._ring or self._ring[0].shape[0] < cap:
            self._grow_ring(cap)

    def reserve_delay(self, samples: int) -> None:
        """Keep room in the delay line for delays up to ``samples`` from now on, so that later
        per-episode delays never regrow it (a training's checkpoint then has the shape a fresh
        build of the same training has). The delayed samples read are the same either way."""
        self._reserved_delay = max(self._reserved_delay, int(samples))
        self._refresh()

    def _deck_on(self) -> None:
        """Start carrying a tilted deck's observation (:func:`deck_observation`): its own
        delay line beside the main one, and the fields of ``latest`` / ``observed``."""
        n, cap = self.n, self._ring[0].shape[0]
        self._deck_ring = np.zeros((cap, n, DECK_FIELDS))
        for st in (self.latest, self.observed):
            st.deck_velocity_normal_m_s, st.deck_roll_rad, st.deck_pitch_rad = np.zeros(n), np.zeros(n), np.zeros(n)
            st.deck_heave_m_s = np.zeros(n)

    def _deliver_deck(self, st: RelativeState, rows: np.ndarray, values: np.ndarray) -> None:
        st.deck_velocity_normal_m_s[rows] = values[rows, 0]
        st.deck_roll_rad[rows] = values[rows, 1]
        st.deck_pitch_rad[rows] = values[rows, 2]
        if values.shape[1] > 3:
            st.deck_heave_m_s[rows] = values[rows, 3]

    def _grow_ring(self, cap: int) -> None:
        """Room for ``cap`` samples in the delay line; the counted ones are kept, in order."""
        n = self.n
        ring = (np.zeros((cap, n, 3)), np.zeros((cap, n, 3)), np.zeros((cap, n, 3)), np.zeros((cap, n)),
                np.full((cap, n), np.nan), np.zeros((cap, n), dtype=np.bool_))
        head, count = (int(x) for x in self._ring_i)
        if self._ring:
            old_cap = self._ring[0].shape[0]
            for age in range(count):
                for new, old in zip(ring, self._ring):
                    new[count - 1 - age] = old[(head - age) % old_cap]
        deck = getattr(self, "_deck_ring", None)
        if deck is not None:
            grown = np.zeros((cap, n, DECK_FIELDS))
            for age in range(count):
                grown[count - 1 - age] = deck[(head - age) % deck.shape[0]]
            self._deck_ring = grown
        self._ring, self._ring_i[0] = ring, count - 1

    def param(self, name: str) -> np.ndarray:
        """(N,) current value of a per-environment setting (one of ``PER_ENV``)."""
        return self._params[name].copy()

    def set_params(self, mask: np.ndarray, **values: np.ndarray) -> None:
        """Per-environment noise, delay, drop and rate settings for the masked environments."""
        mask = np.asarray(mask, dtype=bool)
        for name, value in values.items():
            if name not in self._params:
                raise ConfigError(f"observer: '{name}' is not a per-environment setting ({', '.join(PER_ENV)})")
            v = np.asarray(value, dtype=float)
            if name in _FLOAT:
                if np.any(v < 0) or (name == "drop_probability" and np.any(v >= 1)):
                    raise ConfigError(f"observer: {name} draws must be >= 0 (drop_probability < 1)")
            elif np.any(v < (1 if name == "sample_every" else 0)):
                raise ConfigError(f"observer: {name} draws out of range")
            self._params[name][mask] = v
        self._refresh()

    def reset(self, mask: np.ndarray) -> None:
        """The vehicle of the masked environments was just placed for a new episode."""
        mask = np.asarray(mask, dtype=bool)
        mode = self.config.filter_reset
        if mode is not FilterReset.ORIGINAL:
            self._zero_next[mask] = 1 if mode is FilterReset.AT_PLACEMENT else 2
            self._accel[mask] = 0.0
        self._ring[4][:, mask] = np.nan  # a delayed sample of the previous episode is stale
        self.samples_taken[mask] = 0
        self._ticks[mask] = 0
        self._hist_n[mask] = 0
        if self.config.bursty:  # the link's state at the start: its stationary distribution
            c = self.config
            self.in_burst[mask] = self.rng.random(int(mask.sum())) < c.burst_mean_s / (c.burst_mean_s + c.burst_gap_mean_s)
            self._burst_t[mask] = np.nan

    def restart(self, mask: np.ndarray) -> None:
        """The masked environments' filter as a new observer's (no memory of earlier episodes:
        previous velocity sample, estimate and pending reset cleared), then :meth:`reset`. A
        seeded Gymnasium reset uses it, so that ``reset(seed=s)`` does not depend on the past."""
        mask = np.asarray(mask, dtype=bool)
        self._prev_v[mask], self._prev_t[mask], self._accel[mask], self._zero_next[mask] = 0.0, 0.0, 0.0, 0
        self.reset(mask)

    def episode_start(self, mask: np.ndarray) -> None:
        """The first observation s_0 of the masked environments was read: the end of the
        environment reset, where the authors' code sends the filter its reset signal."""
        if self.config.filter_reset is FilterReset.ORIGINAL:
            mask = np.asarray(mask, dtype=bool)
            self._zero_next[mask] = 1
            self._accel[mask] = 0.0

    def sample(self, p: np.ndarray, v: np.ndarray, yaw: np.ndarray, t_s: float | np.ndarray,
               deck: np.ndarray | None = None) -> RelativeState:
        """One sensing tick from noise-free relative p, v (N, 3) and yaw (N,) at time t_s;
        ``deck``: (N, 4) a tilted deck's normal relative velocity, roll, pitch and heave
        (:func:`deck_observation`; (N, 3) without the heave, which then reads 0), or None (level:
        the sample is exactly as before).

        Returns the sample delivered now (after drops and delay): the newest observation.
        """
        cfg, n, prm = self.config, self.n, self._params
        t = t_s.copy() if isinstance(t_s, np.ndarray) and t_s.shape == (n,) else np.full(n, t_s, dtype=float)
        if deck is not None and getattr(self, "_deck_ring", None) is None:
            self._deck_on()
        if deck is not None and self._plain:
            self._deliver_deck(self.latest, slice(None), deck)
        if self._plain:
            # fast path: no noise, drops or delay -> the filter writes straight into `latest`
            lt = self.latest
            lt.position_m[:] = p
            lt.velocity_m_s[:] = v
            _filter_kernel(lt.velocity_m_s, self._all_valid, t, self._prev_v, self._prev_t, self._accel,
                           self._zero_next, self._cutoff)
            lt.acceleration_m_s2[:] = self._accel
            lt.yaw_rad[:] = yaw
            lt.time_s[:] = t
            self.samples_taken += 1
            return lt
        p = p.copy()
        v = v.copy()
        axes = 3 if cfg.noise_vertical else 2
        # scale arrays draw exactly what a scalar scale draws (normal = loc + scale * z)
        if prm["noise_position_m"].any():
            p[:, :axes] += self.rng.normal(0.0, prm["noise_position_m"][:, None], (n, axes))
        if prm["noise_velocity_m_s"].any():
            v[:, :axes] += self.rng.normal(0.0, prm["noise_velocity_m_s"][:, None], (n, axes))
        valid = np.ones(n, dtype=np.bool_)
        if cfg.bursty:
            valid = self.rng.random(n) >= self._link(t)
        elif prm["drop_probability"].any():
            valid = self.rng.random(n) >= prm["drop_probability"]
        every = prm["sample_every"]
        if (every != 1).any():
            valid &= self._ticks % every == 0
        self._ticks += 1
        _filter_kernel(v, valid, t, self._prev_v, self._prev_t, self._accel, self._zero_next, self._cutoff)
        self.samples_taken += valid
        rp, rv, ra, ryaw, rt, rvalid = self._ring
        cap = rp.shape[0]
        h = int(self._ring_i[0] + 1) % cap
        rp[h], rv[h], ra[h], ryaw[h], rt[h], rvalid[h] = p, v, self._accel, yaw, t, valid
        deck_ring = getattr(self, "_deck_ring", None)
        if deck_ring is not None:
            deck_row = np.zeros((n, DECK_FIELDS))
            if deck is not None:
                deck_row[:, :np.shape(deck)[1]] = deck
            if cfg.noise_vertical and prm["noise_velocity_m_s"].any():  # the normal is the deck's vertical
                deck_row[:, 0] += self.rng.normal(0.0, prm["noise_velocity_m_s"], n)
                if deck is not None and np.shape(deck)[1] > 3:  # the deck's heave: a velocity measured as the rest are
                    deck_row[:, 3] += self.rng.normal(0.0, prm["noise_velocity_m_s"], n)
            deck_ring[h] = deck_row
        count = min(int(self._ring_i[1]) + 1, self._max_delay + 1)
        self._ring_i[:] = h, count
        lt = self.latest
        delay = prm["delay_samples"]
        for d in (np.unique(delay) if self._max_delay else (0,)):
            if count <= d:
                continue  # nothing old enough yet: the previous observation stands
            j = (h - int(d)) % cap
            keep = rvalid[j] & np.isfinite(rt[j]) & (delay == d)
            for dst, src in ((lt.position_m, rp), (lt.velocity_m_s, rv), (lt.acceleration_m_s2, ra)):
                dst[keep] = src[j][keep]
            lt.yaw_rad[keep] = ryaw[j][keep]
            lt.time_s[keep] = rt[j][keep]
            if deck_ring is not None:
                self._deliver_deck(lt, keep, deck_ring[j])
        if cfg.average_samples > 1:
            self._average()
        return lt

    def _link(self, t: np.ndarray) -> np.ndarray:
        """Advance the bursty link to time ``t`` (N,): switch state with the exponential
        durations' chance over the time since its last tick; the drop chance per environment."""
        c = self.config
        dt = np.where(np.isfinite(self._burst_t), t - self._burst_t, 0.0)
        self._burst_t[:] = t
        mean = np.where(self.in_burst, c.burst_mean_s, c.burst_gap_mean_s)
        self.in_burst ^= self.rng.random(self.n) < -np.expm1(-np.maximum(dt, 0.0) / mean)
        return np.where(self.in_burst, c.drop_burst_probability, self._params["drop_probability"])

    def _average(self) -> None:
        """``observed`` from the last ``average_samples`` delivered observations (fewer right
        after a reset): see :class:`ObserverConfig`."""
        lt, k = self.latest, self.config.average_samples
        hp, hv, ht = self._hist
        j = self._hist_next
        hp[j], hv[j], ht[j] = lt.position_m, lt.velocity_m_s, lt.time_s
        self._hist_next = (j + 1) % k
        self._hist_n = np.minimum(self._hist_n + 1, k)
        age = (j - np.arange(k)) % k  # 0: the newest entry
        w = (age[:, None] < self._hist_n[None, :]) / self._hist_n[None, :]  # (k, N) weights, each column sums to 1
        v = np.einsum("kn,knc->nc", w, hv)
        t = np.einsum("kn,kn->n", w, ht)
        ob = self.observed
        ob.position_m[:] = np.einsum("kn,knc->nc", w, hp) + v * (lt.time_s - t)[:, None]
        ob.velocity_m_s[:] = v
        ob.acceleration_m_s2[:] = lt.acceleration_m_s2
        ob.yaw_rad[:] = lt.yaw_rad
        ob.time_s[:] = lt.time_s
        if lt.deck_roll_rad is not None:
            for name in ("deck_velocity_normal_m_s", "deck_roll_rad", "deck_pitch_rad", "deck_heave_m_s"):
                getattr(ob, name)[:] = getattr(lt, name)
