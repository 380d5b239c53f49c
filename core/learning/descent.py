"""How a trained agent's decisions become set-points in the 2D landing (docs/METHOD_VERTICAL.md).

Layer: learning (imports the base modules only).

The paper flies the agent's pitch and roll grid values as they are chosen and holds the
vertical velocity at ``case.v_z_ref_m_s`` (-0.1 m/s) all the way down. :class:`SetpointLaw`
adds these, all off for ``--method paper``:

* **attitude set-point mean** (``attitude_mean_samples`` K): the flight controller receives
  the mean of the agent's last K attitude set-points. In its final goal cell an agent reaches
  values between the grid's by alternating neighbouring grid values every agent step (a
  pulse-width modulation at f_ag / 2, 11.5 Hz on simulation-rpm1.6: the ~12 reversals per
  second of ``jitter_per_s``); K = 2 turns exactly that period-2 alternation into the constant
  value between the two (the grid at half the step) and delays every other command by half an
  agent interval (22 ms, inside the 0-20 ms latency draws of the robust method's training).
* **a flare** (``flare``): the vertical-velocity set-point is a function of the observed height
  h above the touchdown height (deck top plus the vehicle's lowest point): ``v_descent`` above
  ``flare_height_m``, falling linearly in h to ``v_touchdown`` at h = 0. ``v_touchdown`` is
  half the paper's descent; ``v_descent`` is solved so that the descent from the evaluation's
  start height takes as long as the paper's constant one (:func:`flare_descent_m_s`), so the
  horizontal approach keeps the paper's time budget.

* **a level-off** (``level_tilt_rad``, ``level_height_m``): near the deck the flown tilt
  set-point is limited below the clean tilt limit (docs/METHOD_VERTICAL.md section 5).
* **a landing gate** (``gate_*``): below the gate height the descent holds while the observed
  horizontal state is outside the final goal cell, open near the end of the trial (section 6).

* **a capture** (``capture_*``): below the capture height the attitude set-point is no longer
  the agent's but a proportional cascade on the observed relative state, the PI baseline's own
  gains (pitch = k_v (v_x + k_p p_x), roll = -k_v (v_y + k_p p_y), tilt bounded by the level-off's
  14 deg): the agent brings the vehicle over the deck, the capture flies the last decimetres
  (a hand-over, as an autopilot's land mode takes over from a mission; section 7).
* **a deck-tilt bound** (``deck_tilt_*``): on a tilted deck, below ``deck_tilt_height_m`` the
  attitude set-point makes at most ``deck_tilt_rad`` with the deck's observed normal (the
  commanded body axis turned toward the normal): the level-off in the deck's frame, so that a
  vehicle landing near level on a 15 deg deck does not touch it past the clean tilt limit with
  its rotor discs first (docs/METHOD_VERTICAL.md section 9). It acts only where the observation carries a deck attitude.

The robust method (``landing run``'s default) flies the capture, recomputed at 100 Hz while the
agent decides at its own rate (``capture_rate_hz``), with the attitude mean of two
(``[train.method_options] capture``, ``attitude_mean_samples``); the flare, the level-off and the
gate are options (``flare``, ``level_off``, ``landing_gate``), off by default: measured, they do
not reach issue 21's bar and cost landings on the noisy fast decks (docs/RESULTS.md).

The cascaded PI baseline can fly the same vertical profile (``[controller.pi] vertical_law =
"flare"``) and the same gate (``landing_gate``) so that the comparison stays fair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..types import RelativeState

__all__ = ["PAPER_LAW", "SetpointLaw", "bound_deck_tilt", "flare_descent_m_s", "flare_v_z", "touchdown_height_m"]

HEAVE_V_MAX_M_S = 3.0  # heave tracking's vertical set-point bound (a sea state 5 deck's peak speed is ~1.5 m/s)


def touchdown_height_m(deck_top_m: float, vehicle_half_height_m: float) -> float:
    """Height of the vehicle's centre above the ground when its lowest point touches a level deck."""
    return float(deck_top_m + vehicle_half_height_m)


def bound_deck_tilt(pitch_rad: np.ndarray, roll_rad: np.ndarray, deck_pitch_rad: np.ndarray,
                    deck_roll_rad: np.ndarray, limit_rad: float | np.ndarray,
                    fraction: float | np.ndarray = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The attitude set-point whose body z axis makes at most ``limit_rad`` with the deck's normal
    (``fraction`` 1), or is turned that way by ``fraction`` of the excess (0: unchanged).

    The set-point's axis (``R = Rx(roll) Ry(pitch)``, the flight controller's convention, about
    the stability frame) is ``b = (sin p, -sin r cos p, cos r cos p)``; the deck's normal from its
    observed attitude (``Ry(pitch_d) Rx(roll_d)`` e_z, :func:`landing.vehicle.observer.deck_observation`)
    ``n = (sin p_d cos r_d, -sin r_d, cos p_d cos r_d)``. Where their angle a exceeds the limit L
    the axis is turned toward the normal along their great circle to angle a' = a - f (a - L),
    ``(sin a' b + sin(a - a') n) / sin a``, and read back as pitch and roll; elsewhere unchanged."""
    p, r = np.asarray(pitch_rad, dtype=float), np.asarray(roll_rad, dtype=float)
    pd, rd = np.asarray(deck_pitch_rad, dtype=float), np.asarray(deck_roll_rad, dtype=float)
    b = np.stack([np.sin(p), -np.sin(r) * np.cos(p), np.cos(r) * np.cos(p)])
    n = np.stack([np.sin(pd) * np.cos(rd), -np.sin(rd), np.cos(pd) * np.cos(rd)])
    a = np.arccos(np.clip(np.sum(b * n, axis=0), -1.0, 1.0))
    over = a > np.asarray(limit_rad, dtype=float)
    sa = np.where(over, np.sin(a), 1.0)
    lim = a - np.asarray(fraction, dtype=float) * (a - np.broadcast_to(np.asarray(limit_rad, dtype=float), a.shape))
    v = np.where(over, (np.sin(lim) * b + np.sin(a - lim) * n) / sa, b)
    return np.where(over, np.arcsin(np.clip(v[0], -1.0, 1.0)), p), np.where(over, np.arctan2(-v[1], v[2]), r)


def flare_v_z(height_m: np.ndarray, v_descent_m_s: float, v_touchdown_m_s: float, flare_height_m: float) -> np.ndarray:
    """Vertical-velocity set-point (m/s, positive up) at ``height_m`` above the touchdown height:
    -v_descent above ``flare_height_m``, linear in height down to -v_touchdown at 0 (and below)."""
    frac = np.clip(np.asarray(height_m, dtype=float) / flare_height_m, 0.0, 1.0)
    return -(v_touchdown_m_s + (v_descent_m_s - v_touchdown_m_s) * frac)


def _descent_time_s(height_m: float, v_d: float, v_t: float, h_f: float) -> float:
    h_f = min(h_f, height_m)
    above = (height_m - h_f) / v_d
    # dh/dt = -(v_t + k h) with k = (v_d - v_t) / h_f: t = ln(v(h_f) / v_t) / k
    k = (v_d - v_t) / h_f
    return above + (math.log((v_t + k * h_f) / v_t) / k if k > 0 else h_f / v_t)


def flare_descent_m_s(height_m: float, v_reference_m_s: float, v_touchdown_m_s: float, flare_height_m: float) -> float:
    """The descent speed above the flare that makes the whole descent from ``height_m`` take as
    long as a constant ``v_reference_m_s`` (the paper's): bisection on the monotone descent time."""
    target = height_m / v_reference_m_s
    lo, hi = v_reference_m_s, 10.0 * v_reference_m_s
    if _descent_time_s(height_m, hi, v_touchdown_m_s, flare_height_m) > target:
        raise ConfigError(f"a flare of {flare_height_m:g} m down to {v_touchdown_m_s:g} m/s cannot fit the paper's "
                          f"descent time from {height_m:.3g} m; lower flare_height_m or raise v_touchdown")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if _descent_time_s(height_m, mid, v_touchdown_m_s, flare_height_m) > target:
            lo = mid
        else:
            hi = mid
    return hi


@dataclass(frozen=True, kw_only=True)
class SetpointLaw:
    """What the 2D landing loop does with an agent's decisions (see the module docstring).

    Attributes:
        attitude_mean_samples: K, the flight controller gets the mean of the last K attitude
            set-points (1: the paper's, each as chosen).
        flare: fly the flare profile instead of the constant v_z reference.
        v_descent_m_s: descent above the flare (positive number).
        v_touchdown_m_s: descent at touchdown.
        flare_height_m: height above the touchdown height where the flare begins.
        touchdown_height_m: the vehicle centre's height above the ground at touchdown on the
            deck (the observation's relative z is minus the vehicle's height above the ground).
        level_tilt_rad: level-off (0: off): below ``level_height_m`` the commanded attitude's
            tilt (hypot of pitch and roll, an upper bound of the tilt they make) is scaled down
            to at most this.
        level_height_m: observed height above the touchdown height below which the level-off acts.
        level_index: the level-off holds the agent's set-point indices instead (a move that would
            tilt past the limit is not made, an index past it steps back toward level), so the
            agent observes the set-point it flies; default False: the flown set-point is scaled,
            the indices kept (measured better: RESULTS.md).
        height_filter_gain: alpha of the height the level-off and the gate act on (0: the
            observed height as it is): h <- h + v_z dt + alpha (h_observed - h - v_z dt), with v_z
            the last vertical set-point; the steady noise is sigma sqrt(alpha / (2 - alpha)).
        gate_height_m: landing gate (0: off): below this observed height above the touchdown
            height the descent goes on only while the observed horizontal relative state is
            settled (every axis |p| <= ``gate_position_m`` and |v| <= ``gate_velocity_m_s``);
            otherwise the vertical set-point is 0 (hold height).
        gate_position_m, gate_velocity_m_s: the settled bounds (per axis).
        gate_until_s: from this time after the trial's start the gate stays open (the
            evaluation's time budget: it leaves the descent from the gate height to the deck).
        gate_filter_s: time constant of the first-order low-pass the settled test reads the
            horizontal position and velocity through (0: the observation as it is); a
            controller at rate f uses alpha = 1 - exp(-1 / (f tau)), so the agent and the PI
            filter alike.
        capture_height_m: the capture (0: off): below this observed height above the touchdown
            height the attitude set-point is the capture law's instead of the agent's.
        capture_velocity_gain_rad_per_m_s, capture_position_gain_per_s: the law's k_v and k_p
            (defaults: the PI baseline's inner 8 deg per m/s and outer 3 /s).
        capture_tilt_rad: the largest tilt the capture commands (both angles scaled alike).
        capture_rate_hz: the rate the capture is recomputed at (0: the agent's, at its
            decisions). Above the agent's rate the controller ticks at this rate: the agent still
            decides every 1 / f_ag of the controller's time and its set-point is held between,
            while the capture reads every tick's observation, as an autopilot's land mode runs
            at its estimator's rate (:class:`landing.learning.controller.AgentController`).
        capture_mean_samples: with ``capture_rate_hz`` > 0, the capture is recomputed every k
            ticks from the mean of those k ticks' observations and held for the next k: a
            decimation with its boxcar anti-alias filter, so the set-point neither follows each
            sample's noise nor aliases it. The mean, (k - 1) / 2 ticks old, is advanced by
            k - 1 ticks to the middle of the hold (the position by the mean velocity, the
            velocity by the acceleration g tan(tilt) of the mean set-point flown over the
            window), so on average it is as fresh as the per-tick capture's. 1: recomputed every
            tick from that tick's observation.
        heave_gain: heave tracking (0: off): the vertical set-point follows the deck, each
            agent step v_z <- v_z + g (c - c*), with c the observed closing speed (the relative
            vertical velocity, platform minus vehicle) and c* the law's descent speed (the flare's
            or the paper's, 0 while the gate holds): on a heaving deck the vehicle descends
            relative to the deck, as the PI's relative z loop does (section 8).
        approach_height_m: the deck approach (0: off): above this observed height over the
            touchdown height the closing speed is at least the one that reaches it by
            ``approach_until_s`` after the trial's start (:meth:`approach_closing_m_s`), at most
            ``approach_max_m_s``; below it the law's descent (section 8: a start high over a
            heaving deck's trough then lands within the trial).
        approach_until_s: the time by which the approach reaches ``approach_height_m``.
        approach_max_m_s: the approach's largest closing speed.
        deck_tilt_rad: the deck-tilt bound (0: off): below ``deck_tilt_height_m`` observed
            height over the touchdown height, the attitude set-point makes at most this angle
            with a tilted deck's observed normal (:func:`bound_deck_tilt`).
        deck_tilt_height_m: where the deck-tilt bound acts.
        deck_tilt_closing_m_s: below this observed closing speed along the deck's normal (on
            the surface under the vehicle) the bound asks no lean toward the normal: the cone
            widens to the deck's own tilt (at most level), so a lean that has carried the vehicle
            down the slope until the surface falls away nearly as fast as it descends stops
            accelerating it, and no lean away from the deck brakes it into the contact.
        deck_tilt_yield_from_m, deck_tilt_yield_to_m: the bound yields to the capture off the
            deck's centre: at an observed horizontal offset up to ``from`` it acts in full,
            beyond ``to`` not at all, in between it turns the set-point by that fraction of its
            excess (linear). Centred first, then tilted: on a tilted deck that travels, a bound in
            full kept the vehicle from leaning after the deck and it timed out beside it.
    """

    attitude_mean_samples: int = 1
    flare: bool = False
    v_descent_m_s: float = 0.1
    v_touchdown_m_s: float = 0.05
    flare_height_m: float = 0.2
    touchdown_height_m: float = 0.365
    level_tilt_rad: float = 0.0
    level_height_m: float = 0.2
    level_index: bool = False
    height_filter_gain: float = 0.0
    gate_height_m: float = 0.0
    gate_position_m: float = 0.161
    gate_velocity_m_s: float = 0.371
    gate_until_s: float = 1e9
    gate_filter_s: float = 0.0
    capture_height_m: float = 0.0
    capture_velocity_gain_rad_per_m_s: float = math.radians(8.0)
    capture_position_gain_per_s: float = 3.0
    capture_tilt_rad: float = math.radians(14.0)
    capture_rate_hz: float = 0.0
    capture_mean_samples: int = 1
    heave_gain: float = 0.0
    approach_height_m: float = 0.0
    approach_until_s: float = 0.0
    approach_max_m_s: float = 0.5
    deck_tilt_rad: float = 0.0
    deck_tilt_height_m: float = 0.05
    deck_tilt_closing_m_s: float = 0.05
    deck_tilt_yield_from_m: float = 0.15
    deck_tilt_yield_to_m: float = 0.25

    def __post_init__(self) -> None:
        for key, hi in (("height_filter_gain", 1.0), ("level_tilt_rad", math.pi / 2), ("level_height_m", 10.0), ("gate_height_m", 10.0),
                        ("gate_position_m", 10.0), ("gate_velocity_m_s", 10.0), ("gate_until_s", 1e9), ("gate_filter_s", 10.0),
                        ("capture_height_m", 10.0), ("capture_velocity_gain_rad_per_m_s", 10.0),
                        ("capture_position_gain_per_s", 100.0), ("capture_tilt_rad", math.pi / 2),
                        ("capture_rate_hz", 1000.0),
                        ("heave_gain", 1.0), ("approach_height_m", 10.0), ("approach_until_s", 1e4),
                        ("approach_max_m_s", HEAVE_V_MAX_M_S), ("deck_tilt_rad", math.pi / 2),
                        ("deck_tilt_height_m", 10.0), ("deck_tilt_closing_m_s", 10.0), ("deck_tilt_yield_from_m", 10.0),
                        ("deck_tilt_yield_to_m", 10.0)):
            v = getattr(self, key)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= hi):
                raise ConfigError(f"{key} = {v!r} must be a number in [0, {hi:g}]")
        if self.deck_tilt_yield_to_m <= self.deck_tilt_yield_from_m:
            raise ConfigError(f"deck_tilt_yield_to_m = {self.deck_tilt_yield_to_m:g} must exceed deck_tilt_yield_from_m = "
                              f"{self.deck_tilt_yield_from_m:g}")
        if not (isinstance(self.attitude_mean_samples, int) and 1 <= self.attitude_mean_samples <= 16):
            raise ConfigError(f"attitude_mean_samples = {self.attitude_mean_samples!r} must be an integer in 1..16")
        if not (isinstance(self.capture_mean_samples, int) and not isinstance(self.capture_mean_samples, bool)
                and 1 <= self.capture_mean_samples <= 100):
            raise ConfigError(f"capture_mean_samples = {self.capture_mean_samples!r} must be an integer in 1..100")
        for key in ("v_descent_m_s", "v_touchdown_m_s", "flare_height_m"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= 10):
                raise ConfigError(f"{key} = {v!r} must be a number in (0, 10]")
        if self.v_touchdown_m_s > self.v_descent_m_s:
            raise ConfigError(f"v_touchdown_m_s = {self.v_touchdown_m_s:g} must not exceed v_descent_m_s = "
                              f"{self.v_descent_m_s:g}")

    @property
    def is_paper(self) -> bool:
        return (self.attitude_mean_samples == 1 and not self.flare and not self.gated and not self.levels
                and not self.captures and not self.tracks_heave and not self.approaches and not self.bounds_deck_tilt)

    @property
    def bounds_deck_tilt(self) -> bool:
        return self.deck_tilt_rad > 0

    def deck_tilt(self, pitch_rad: np.ndarray, roll_rad: np.ndarray, rel: RelativeState,
                  height_m: np.ndarray | None = None, offset_xy_m: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """The deck-tilt bound on the attitude set-point (:func:`bound_deck_tilt`) below
        ``deck_tilt_height_m``, for an observation ``rel`` (:class:`landing.RelativeState`) that
        carries a deck attitude; the set-point unchanged otherwise. ``offset_xy_m`` (N, 2): the
        horizontal relative position the yield off the centre reads (None: the observation's),
        the one the set-point was computed from (the capture from the mean of k ticks')."""
        deck_pitch, deck_roll = rel.deck_pitch_rad, rel.deck_roll_rad
        if not self.bounds_deck_tilt or deck_pitch is None or deck_roll is None:
            return pitch_rad, roll_rad
        z = np.asarray(rel.position_m)[:, 2]
        low = (self.height_m(z) if height_m is None else np.asarray(height_m)) < self.deck_tilt_height_m
        limit = np.full(len(z), self.deck_tilt_rad)
        closing = rel.deck_velocity_normal_m_s
        if closing is not None:  # falling away: no lean toward the normal, none away from level either
            level = np.arccos(np.clip(np.cos(deck_pitch) * np.cos(deck_roll), -1.0, 1.0))
            limit = np.where(np.asarray(closing) >= self.deck_tilt_closing_m_s, limit, np.maximum(limit, level))
        xy = np.asarray(rel.position_m)[:, :2] if offset_xy_m is None else np.asarray(offset_xy_m)
        offset = np.hypot(xy[:, 0], xy[:, 1])  # observed (or the mean the set-point came from)
        span = self.deck_tilt_yield_to_m - self.deck_tilt_yield_from_m
        fraction = np.clip((self.deck_tilt_yield_to_m - offset) / span, 0.0, 1.0)  # yields off the centre
        bp, br = bound_deck_tilt(pitch_rad, roll_rad, deck_pitch, deck_roll, limit, fraction)
        return np.where(low, bp, pitch_rad), np.where(low, br, roll_rad)

    @property
    def approaches(self) -> bool:
        return self.approach_height_m > 0

    def approach_closing_m_s(self, height_m: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        """The deck approach's closing speed (>= 0, m/s): above ``approach_height_m`` the speed
        that covers the height left to it by ``approach_until_s`` (``approach_max_m_s`` once that
        time has come), below it 0 (the law's descent alone)."""
        h, t = np.asarray(height_m, dtype=float), np.asarray(time_s, dtype=float)
        if not self.approaches:
            return np.zeros_like(h)
        left = self.approach_until_s - t
        need = np.where(left > 0, (h - self.approach_height_m) / np.maximum(left, 1e-9), self.approach_max_m_s)
        return np.where(h > self.approach_height_m, np.clip(need, 0.0, self.approach_max_m_s), 0.0)

    @property
    def tracks_heave(self) -> bool:
        return self.heave_gain > 0

    @property
    def captures(self) -> bool:
        return self.capture_height_m > 0

    def capture(self, pitch_rad: np.ndarray, roll_rad: np.ndarray, rel_position_m: np.ndarray,
                rel_velocity_m_s: np.ndarray, height_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The capture: below ``capture_height_m`` the attitude from the observed relative state
        (platform minus vehicle, stability frame): pitch = k_v (v_x + k_p p_x), roll = -k_v (v_y +
        k_p p_y), the tilt at most ``capture_tilt_rad``; above it ``pitch_rad``, ``roll_rad``."""
        if not self.captures:
            return pitch_rad, roll_rad
        cp, cr, low = self.capture_setpoint(rel_position_m, rel_velocity_m_s, height_m)
        return np.where(low, cp, pitch_rad), np.where(low, cr, roll_rad)

    def capture_setpoint(self, rel_position_m: np.ndarray, rel_velocity_m_s: np.ndarray,
                         height_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The capture law's pitch and roll set-points and where it acts (below its height)."""
        p, v = np.asarray(rel_position_m), np.asarray(rel_velocity_m_s)
        kv, kp = self.capture_velocity_gain_rad_per_m_s, self.capture_position_gain_per_s
        cp, cr = kv * (v[:, 0] + kp * p[:, 0]), -kv * (v[:, 1] + kp * p[:, 1])
        tilt = np.hypot(cp, cr)
        scale = np.where(tilt > self.capture_tilt_rad, self.capture_tilt_rad / np.maximum(tilt, 1e-12), 1.0)
        h = self.height_m(p[:, 2]) if height_m is None else np.asarray(height_m)
        return cp * scale, cr * scale, h < self.capture_height_m

    @property
    def gated(self) -> bool:
        return self.gate_height_m > 0

    @property
    def levels(self) -> bool:
        return self.level_tilt_rad > 0

    @property
    def sets_vertical(self) -> bool:
        """The law replaces the loop's constant v_z (flare, gate, heave tracking or a faster approach)."""
        return self.flare or self.gated or self.tracks_heave or self.approaches or self.v_descent_m_s > 0.1

    def height_m(self, rel_position_z_m: np.ndarray) -> np.ndarray:
        """Observed height above the touchdown height from the observation's relative z."""
        return -np.asarray(rel_position_z_m, dtype=float) - self.touchdown_height_m

    def level(self, pitch_rad: np.ndarray, roll_rad: np.ndarray, rel_position_z_m: np.ndarray,
              height_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The level-off: below ``level_height_m`` the attitude set-point's tilt is at most
        ``level_tilt_rad`` (both angles scaled alike, the direction kept). ``height_m``: the
        (filtered) height to act on instead of the one observed in ``rel_position_z_m``."""
        if not self.levels:
            return pitch_rad, roll_rad
        tilt = np.hypot(pitch_rad, roll_rad)
        h = self.height_m(rel_position_z_m) if height_m is None else np.asarray(height_m)
        low = h < self.level_height_m
        scale = np.where(low & (tilt > self.level_tilt_rad), self.level_tilt_rad / np.maximum(tilt, 1e-12), 1.0)
        return pitch_rad * scale, roll_rad * scale

    def level_indices(self, idx: np.ndarray, old: np.ndarray, grid_rad: np.ndarray, n_theta: int,
                      rel_position_z_m: np.ndarray, height_m: np.ndarray | None = None) -> np.ndarray:
        """The level-off on the indices (2, n) of pitch and roll: below ``level_height_m`` a move
        that tilts past ``level_tilt_rad`` is undone, and an index pair still past it (entering
        the band) steps its larger axis toward level until it is within."""
        low = (self.height_m(rel_position_z_m) if height_m is None else np.asarray(height_m)) < self.level_height_m
        tilt = lambda i: np.hypot(grid_rad[i[0]], grid_rad[i[1]])
        out = np.where((low & (tilt(idx) > self.level_tilt_rad + 1e-9))[None, :], old, idx)
        for _ in range(2 * n_theta):
            over = low & (tilt(out) > self.level_tilt_rad + 1e-9)
            if not over.any():
                break
            big = np.argmax(np.abs(out - n_theta), axis=0)
            for ax in (0, 1):
                m = over & (big == ax)
                out[ax, m] -= np.sign(out[ax, m] - n_theta)
        return out

    def settled(self, rel_position_m: np.ndarray, rel_velocity_m_s: np.ndarray) -> np.ndarray:
        """Every horizontal axis within the gate's bounds (observed relative state)."""
        p, v = np.asarray(rel_position_m)[:, :2], np.asarray(rel_velocity_m_s)[:, :2]
        return (np.abs(p) <= self.gate_position_m).all(axis=1) & (np.abs(v) <= self.gate_velocity_m_s).all(axis=1)

    def gate(self, v_z_m_s: np.ndarray, rel_position_m: np.ndarray, rel_velocity_m_s: np.ndarray,
             time_s: np.ndarray, height_m: np.ndarray | None = None, horizontal: np.ndarray | None = None
             ) -> np.ndarray:
        """The landing gate on a vertical set-point: 0 (hold height) below ``gate_height_m``
        while not settled and before ``gate_until_s``; ``v_z_m_s`` otherwise. ``horizontal``:
        the filtered (p_x, p_y, v_x, v_y) to test instead of the observation."""
        v_z = np.asarray(v_z_m_s, dtype=float)
        if not self.gated:
            return v_z
        h = self.height_m(np.asarray(rel_position_m)[:, 2]) if height_m is None else np.asarray(height_m)
        below = h < self.gate_height_m
        if horizontal is not None:
            hz = np.asarray(horizontal)
            calm = self.settled(hz[:, :2], hz[:, 2:])
        else:
            calm = self.settled(rel_position_m, rel_velocity_m_s)
        hold = below & ~calm & (np.asarray(time_s) < self.gate_until_s)
        return np.where(hold, 0.0, v_z)

    @classmethod
    def derived(cls, case: object, *, attitude_mean_samples: int = 2, flare: bool = True,
                deck_top_m: float = 0.305, vehicle_half_height_m: float = 0.06,
                flare_height_m: float | None = None, level: bool = False, gate: bool = False,
                approach_s: float | None = None, max_tilt_deg: float = 15.0, gate_margin_s: float = 0.5,
                level_tilt_deg: float | None = None, level_index: bool = False,
                level_margin_deg: float = 1.0, level_height_m: float | None = None,
                height_filter_gain: float = 0.0, gate_filter_s: float = 0.0,
                capture_height_m: float = 0.0, capture_velocity_gain_deg_per_m_s: float = 8.0,
                capture_position_gain_per_s: float = 3.0, capture_rate_hz: float = 0.0,
                capture_mean_samples: int = 1, heave_gain: float = 0.0, approach_height_m: float = 0.0,
                approach_margin_s: float = 1.5, deck_tilt: bool = False,
                deck_tilt_height_m: float | None = None, deck_tilt_margin_deg: float = 2.0) -> SetpointLaw:
        """The robust method's law for ``case``: v_touchdown = |v_z_ref| / 2, the flare over
        twice the paper's position noise (0.2 m: the observed height's 0.1 m noise stays inside
        it), v_descent from :func:`flare_descent_m_s` (the paper's descent time), or, with
        ``approach_s``, the descent above the flare that reaches it in that time.

        ``level``: below the flare height (without a flare: 0.2 m as well) the tilt set-point
        is at most ``max_tilt_deg`` (the clean limit) less ``level_margin_deg`` (the attitude
        loop's tracking error at contact, measured below 0.5 deg), or ``level_tilt_deg``. ``gate``: the landing gate
        at the same height, settled = the final curriculum step's goal cell on both axes
        (|p| <= beta sigma^2n p_max, |v| <= beta sigma^n v_max), open from
        t_max_eval - (descent from the gate height) - ``gate_margin_s``. ``capture_height_m``
        (0: none): the capture below that height, k_v = ``capture_velocity_gain_deg_per_m_s``
        and k_p = ``capture_position_gain_per_s`` (8 and 3: the PI baseline's; the robust method
        flies 18 and 2), recomputed at ``capture_rate_hz`` (0: the agent's rate) from the mean of
        ``capture_mean_samples`` ticks, its tilt bounded
        by ``max_tilt_deg`` less ``level_margin_deg``.
        ``deck_tilt``: the deck-tilt bound at the limit less ``deck_tilt_margin_deg`` (2 deg: the
        capture's steadier set-point sits at the cone's edge, and the attitude at contact went
        1.5 deg past it at p95 on the noisy 15 deg incline), below ``deck_tilt_height_m``
        (default 0.05 m)."""
        v_ref = abs(case.v_z_ref_m_s)  # type: ignore[attr-defined]
        td = touchdown_height_m(deck_top_m, vehicle_half_height_m)
        h_f = 0.2 if flare_height_m is None else flare_height_m
        height = case.z_init_eval_m - td  # type: ignore[attr-defined]
        v_t = v_ref / 2 if flare else v_ref
        if approach_s is not None:
            if not (isinstance(approach_s, (int, float)) and 0 < approach_s and (height - h_f) / approach_s <= 10):
                raise ConfigError(f"approach_s = {approach_s!r} must be a positive time (s) to the gate height")
            v_d = max((height - h_f) / approach_s, v_t)
        else:
            v_d = flare_descent_m_s(height, v_ref, v_t, h_f) if flare else v_ref
        extra: dict[str, float] = {}
        if level:
            extra["level_tilt_rad"] = math.radians(max_tilt_deg - level_margin_deg if level_tilt_deg is None
                                                   else level_tilt_deg)
            extra["level_height_m"] = h_f if level_height_m is None else level_height_m
            extra["level_index"] = level_index
            extra["height_filter_gain"] = height_filter_gain
        if heave_gain > 0:
            extra["heave_gain"] = heave_gain
        if approach_height_m > 0:  # reach it in time for the law's descent below it, with the paper's margin
            extra["approach_height_m"] = approach_height_m
            extra["approach_until_s"] = max(0.0, case.t_max_eval_s - approach_height_m / v_t  # type: ignore[attr-defined]
                                            - approach_margin_s)
        if capture_height_m > 0:
            extra["capture_height_m"] = capture_height_m
            extra["capture_velocity_gain_rad_per_m_s"] = math.radians(capture_velocity_gain_deg_per_m_s)
            extra["capture_position_gain_per_s"] = capture_position_gain_per_s
            extra["capture_rate_hz"] = capture_rate_hz
            extra["capture_mean_samples"] = capture_mean_samples
            extra["capture_tilt_rad"] = math.radians(max_tilt_deg - level_margin_deg)
        if deck_tilt:
            extra["deck_tilt_rad"] = math.radians(max_tilt_deg - deck_tilt_margin_deg)
            extra["deck_tilt_height_m"] = 0.05 if deck_tilt_height_m is None else deck_tilt_height_m
        if gate:
            g = case.goals(case.n_cs)  # type: ignore[attr-defined]
            # the descent below the gate: through the flare from v_d, else at v_t (the paper's 0.1 m/s)
            below = _descent_time_s(h_f, v_d, v_t, h_f) if flare else h_f / v_t
            extra.update(gate_height_m=h_f, gate_position_m=float(g["p"][-1]) * case.p_max_m,  # type: ignore[attr-defined]
                         gate_velocity_m_s=float(g["v"][-1]) * case.v_max_m_s,  # type: ignore[attr-defined]
                         gate_until_s=max(0.0, case.t_max_eval_s - below - gate_margin_s),  # type: ignore[attr-defined]
                         gate_filter_s=gate_filter_s)
        return cls(attitude_mean_samples=attitude_mean_samples, flare=flare, v_descent_m_s=v_d,
                   v_touchdown_m_s=v_t, flare_height_m=h_f, touchdown_height_m=td, **extra)  # type: ignore[arg-type]

    def vertical(self, v_z_loop_m_s: np.ndarray, rel_position_m: np.ndarray, rel_velocity_m_s: np.ndarray,
                 time_s: np.ndarray, height_m: np.ndarray | None = None,
                 horizontal: np.ndarray | None = None, closing_m_s: np.ndarray | None = None) -> np.ndarray:
        """The vertical set-point: the flare's (without a flare: -v_descent above the flare
        height, -v_touchdown below) through the gate; with heave tracking, the last set-point
        ``v_z_loop_m_s`` (the loop passes it back) moved toward the closing speed that descent
        asks for, relative to the deck. ``closing_m_s``: where finite, the closing speed a
        learned vertical axis chose (:mod:`landing.learning.vertical`) in place of the law's."""
        z = np.asarray(rel_position_m)[:, 2]
        if self.flare:
            v_z = self.v_z(z)
        else:  # -v_descent above the flare height, -v_touchdown below (no flare: both the paper's by default)
            v_z = np.where(self.height_m(z) > self.flare_height_m, -self.v_descent_m_s, -self.v_touchdown_m_s)
        if closing_m_s is not None:
            chosen = np.asarray(closing_m_s, dtype=float)
            v_z = np.where(np.isfinite(chosen), -chosen, v_z)
        v_z = self.gate(v_z, rel_position_m, rel_velocity_m_s, time_s, height_m, horizontal)
        if self.approaches:  # at least the deck approach's closing speed (descent is a negative v_z)
            v_z = np.minimum(v_z, -self.approach_closing_m_s(self.height_m(z) if height_m is None else height_m,
                                                             time_s))
        if not self.tracks_heave:
            return v_z
        closing = np.asarray(rel_velocity_m_s)[:, 2]  # platform minus vehicle: positive while closing
        step = self.heave_gain * (closing - (-v_z))
        return np.clip(np.asarray(v_z_loop_m_s, dtype=float) + step, -HEAVE_V_MAX_M_S, HEAVE_V_MAX_M_S)

    def filter_horizontal(self, estimate: np.ndarray, rel_position_m: np.ndarray, rel_velocity_m_s: np.ndarray,
                          dt_s: float, fresh: np.ndarray) -> np.ndarray:
        """One step of the settled test's low-pass (``gate_filter_s``) on (p_x, p_y, v_x, v_y)
        per environment, shape (n, 4); ``fresh`` rows start at the observation."""
        obs = np.concatenate([np.asarray(rel_position_m)[:, :2], np.asarray(rel_velocity_m_s)[:, :2]], axis=1)
        if self.gate_filter_s <= 0:
            return obs
        alpha = 1.0 - math.exp(-dt_s / self.gate_filter_s)
        est = np.asarray(estimate) + alpha * (obs - np.asarray(estimate))
        return np.where(np.asarray(fresh)[:, None], obs, est)

    def filter_height(self, estimate_m: np.ndarray, rel_position_z_m: np.ndarray, v_z_m_s: np.ndarray,
                      dt_s: float, fresh: np.ndarray) -> np.ndarray:
        """One step of the height filter (``height_filter_gain``): the estimate moved by the last
        vertical set-point, pulled toward the observed height; ``fresh`` rows start at the
        observed height. Gain 0: the observed height."""
        observed = self.height_m(rel_position_z_m)
        if self.height_filter_gain <= 0:
            return observed
        predicted = np.asarray(estimate_m) + np.asarray(v_z_m_s, dtype=float) * dt_s
        est = predicted + self.height_filter_gain * (observed - predicted)
        return np.where(fresh, observed, est)

    def v_z(self, rel_position_z_m: np.ndarray) -> np.ndarray:
        """The flare's v_z set-point from the observation's relative z (platform origin minus vehicle)."""
        height = -np.asarray(rel_position_z_m, dtype=float) - self.touchdown_height_m
        return flare_v_z(height, self.v_descent_m_s, self.v_touchdown_m_s, self.flare_height_m)


PAPER_LAW = SetpointLaw()
