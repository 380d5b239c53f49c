"""Cascaded PI baseline ``pi`` (METHOD.md 8.3, A15, A16): the paper's non-learning comparison.

One cascade per axis, all built from :class:`landing.pid.PID` (the ROS ``pid`` package
semantics: filtered-error P, clamped integral, saturated output):

* outer loop, 50 Hz: relative position (stability frame, platform minus vehicle, set-point 0)
  -> relative-velocity set-point;
* inner loop, 100 Hz: relative velocity -> pitch (x) or roll (y) in DEGREES, converted to rad,
  or total thrust in N (z), handed to the flight controller as ``Setpoints.thrust_n`` in place
  of its own v_z PID.

Signs are the launch file's (A15): x inner Kp -8, Ki -1; y inner Kp +8, Ki +1. With
e = set-point - state and the RotorS convention R = Rz Rx(roll) Ry(pitch), a platform ahead
(rel. x > 0) gives a positive pitch and a platform to the left (rel. y > 0) a negative roll,
both accelerating the vehicle toward the platform. The yaw loop (Kp 8, Ki 1, +-pi, windup 5)
is identical to the core flight controller's yaw PID, so the controller only hands it the
relative-yaw set-point pi/4 (A16).

The velocity and attitude limits are derived from the case (``case.v_max_m_s``,
``case.theta_max_rad``: 3.39 m/s and 21.38 deg for simulation-rpm1.6, 0.8 m/s and 5.59 deg
for hardware-rpm0.4), never typed in.

Reset (A23): in the original the PID nodes ran on between episodes, so the z inner integral
kept whatever it had accumulated, roughly the hover thrust. Starting from an empty integral
would drop the vehicle (zero thrust) for the first second, so :meth:`CascadedPI.reset` sets
the z inner integral to ``hover_thrust / Ki`` (Ki * I = m g = 7.02 N, I = -3.51 within the
windup 5): the controller starts at hover thrust, exactly where the flight controller's own
reset leaves the vehicle. Every other integral, the error histories and the filters start
at zero.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import landing
import numpy as np
from landing import ConfigError, RelativeState, Setpoints, TrainingCase, VehicleParams
from landing.learning.descent import SetpointLaw
from landing.types import PlatformGeometry
from landing.vehicle.pid import PID, PIDGains

__all__ = ["CascadedPI", "PIConfig", "landing_register_controllers", "make_pi"]

GRAVITY_M_S2 = 9.8  # the Gazebo world's (A17); the core's VehicleConfig default


@dataclass(frozen=True, kw_only=True)
class PIConfig:
    """Gains and limits of the cascaded PI baseline (defaults: the authors' launch file).

    Windup limits bound the integral of the loop's error (ROS pid semantics), not Ki times it.

    Attributes:
        outer_rate_hz: rate of the position (outer) loops; the original published their state
            and set-point at 50 Hz. Must divide ``inner_rate_hz``.
        inner_rate_hz: rate of the velocity (inner) loops and of the controller (100 Hz).
        x_outer_kp_per_s, x_outer_ki_per_s2, x_outer_windup_m_times_s: x position loop,
            position error (m) -> relative-velocity set-point (m/s).
        y_outer_kp_per_s, y_outer_ki_per_s2, y_outer_windup_m_times_s: the same for y.
        velocity_limit_m_s: bound on the x and y velocity set-points; None: ``case.v_max_m_s``.
        x_inner_kp_deg_per_m_s, x_inner_ki_deg_per_m, x_inner_windup_m: x velocity loop,
            velocity error (m/s) -> pitch set-point (deg).
        y_inner_kp_deg_per_m_s, y_inner_ki_deg_per_m, y_inner_windup_m: y velocity loop ->
            roll set-point (deg).
        attitude_limit_deg: bound on pitch and roll; None: ``case.theta_max_rad`` in degrees.
        z_outer_kp_per_s, z_outer_ki_per_s2, z_outer_windup_m_times_s: z position loop
            (state -altitude above the platform origin, set-point 0).
        z_velocity_limit_m_s: bound on the vertical relative-velocity set-point (descent rate).
        z_inner_kp_n_per_m_s, z_inner_ki_n_per_m, z_inner_windup_m: z velocity loop ->
            total thrust (N).
        thrust_min_n, thrust_max_n: thrust saturation.
        yaw_rel_rad: relative-yaw set-point for the core's yaw PID; None:
            ``case.eval_yaw_rel_rad`` (pi/4, A16).
        hover_thrust_n: thrust the z integral carries after a reset; None: the vehicle's
            m g (Hummingbird: 0.716 kg * 9.8 m/s^2 = 7.02 N). 0 starts with an empty integral.
        reference_mass_kg: the mass the vertical loop (gains and thrust limits in N) was tuned
            for; another body's loop is scaled by its mass over this one.
        vertical_law: ``"paper"`` (the z position loop above, the authors' launch file) or
            ``"flare"``: the vertical relative-velocity set-point follows the robust agent's
            flare profile (:class:`landing.learning.descent.SetpointLaw`, derived from the case and the
            body exactly as the agent's), so both descend and touch down alike. Unset (None):
            ``"paper"`` on its own; beside an agent (``landing run --controller pi``,
            ``landing eval RUN --controller pi``) the agent's: ``"flare"`` when the agent flares.
        flare_height_m: the flare's height above the touchdown height (``"flare"`` only).
        landing_gate: the robust agent's landing gate on the vertical set-point (below the
            flare height the descent holds while the observed horizontal state is outside the
            final goal cell, open near the end of the trial; docs/METHOD_VERTICAL.md), derived
            from the case exactly as the agent's; with it the PI flies the gate's whole vertical
            profile (the approach of ``gate_approach_s``, then the flare or the paper's speed).
            Unset (None): off on its own, the agent's beside it.
        gate_approach_s, gate_filter_s: the gate's approach time and settled-test low-pass
            (``[train.method_options]`` of the same names; beside an agent: the agent's).
        deck_approach_height_m: the robust agent's deck approach (docs/METHOD_VERTICAL.md
            section 8; 0: off): above this height over the touchdown height the descent is at
            least the speed that reaches it in time for the paper's descent below it to land
            within the trial, derived from the case exactly as the agent's. Unset (None): off on
            its own, the agent's beside it.
        deck_tilt: the robust agent's deck-tilt bound (section 9): on a tilted deck, below
            ``deck_tilt_height_m`` over the touchdown height the attitude set-point makes at most
            the clean tilt limit less 1 deg with the deck's observed normal. Unset (None): off
            on its own, the agent's beside it (with the agent's height).
        deck_tilt_height_m: where the deck-tilt bound acts.
    """

    outer_rate_hz: float = 50.0
    inner_rate_hz: float = 100.0
    x_outer_kp_per_s: float = 3.0
    x_outer_ki_per_s2: float = 0.0
    x_outer_windup_m_times_s: float = 5.0
    y_outer_kp_per_s: float = 3.0
    y_outer_ki_per_s2: float = 0.0
    y_outer_windup_m_times_s: float = 5.0
    velocity_limit_m_s: float | None = None
    x_inner_kp_deg_per_m_s: float = -8.0
    x_inner_ki_deg_per_m: float = -1.0
    x_inner_windup_m: float = 5.0
    y_inner_kp_deg_per_m_s: float = 8.0
    y_inner_ki_deg_per_m: float = 1.0
    y_inner_windup_m: float = 5.0
    attitude_limit_deg: float | None = None
    z_outer_kp_per_s: float = 1.0
    z_outer_ki_per_s2: float = 0.0
    z_outer_windup_m_times_s: float = 5.0
    z_velocity_limit_m_s: float = 0.1
    z_inner_kp_n_per_m_s: float = -4.0
    z_inner_ki_n_per_m: float = -2.0
    z_inner_windup_m: float = 5.0
    thrust_min_n: float = 0.0
    thrust_max_n: float = 20.0
    yaw_rel_rad: float | None = None
    hover_thrust_n: float | None = None
    reference_mass_kg: float = 0.716
    vertical_law: str | None = None
    flare_height_m: float = 0.2
    landing_gate: bool | None = None
    gate_approach_s: float | None = None
    gate_filter_s: float = 0.0
    deck_approach_height_m: float | None = None
    deck_tilt: bool | None = None
    deck_tilt_height_m: float = 0.05

    def __post_init__(self) -> None:
        def bad(key: str, rule: str) -> ConfigError:
            return ConfigError(f"controller pi: {key} = {getattr(self, key)!r} is invalid; it must be {rule}")

        h = self.deck_approach_height_m
        if h is not None and (isinstance(h, bool) or not isinstance(h, (int, float)) or not 0.0 <= h <= 10.0):
            raise bad("deck_approach_height_m", "in [0, 10] m (0: no deck approach; unset: the agent's)")

        if self.vertical_law not in (None, "paper", "flare"):
            raise bad("vertical_law", "'paper' or 'flare' (or unset: the compared agent's, else 'paper')")
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None or f.name == "vertical_law":
                continue
            if f.name in ("landing_gate", "deck_tilt"):
                if not isinstance(value, bool):
                    raise bad(f.name, "true or false (or unset: the compared agent's, else off)")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise bad(f.name, "a finite number")
        if self.gate_approach_s is not None and not 1.0 <= self.gate_approach_s <= 1000.0:
            raise bad("gate_approach_s", "in [1, 1000] s (or unset: the paper's descent time)")
        if not 0.0 <= self.gate_filter_s <= 10.0:
            raise bad("gate_filter_s", "in [0, 10] s")
        if not 0.0 < self.deck_tilt_height_m <= 2.0:
            raise bad("deck_tilt_height_m", "in (0, 2] m")
        for key in ("outer_rate_hz", "inner_rate_hz", "z_velocity_limit_m_s", "reference_mass_kg"):
            if not getattr(self, key) > 0:
                raise bad(key, "> 0")
        for key in ("velocity_limit_m_s", "attitude_limit_deg"):
            value = getattr(self, key)
            if value is not None and not value > 0:
                raise bad(key, "> 0 (or unset to derive it from the case)")
        if self.attitude_limit_deg is not None and self.attitude_limit_deg >= 90:
            raise bad("attitude_limit_deg", "below 90 deg")
        for key in [f.name for f in fields(self) if "_windup_" in f.name]:
            if getattr(self, key) < 0:
                raise bad(key, ">= 0")
        for key in ("outer_rate_hz", "inner_rate_hz"):
            if not getattr(self, key) <= 10_000:
                raise bad(key, "<= 10000 Hz")
        ratio = self.inner_rate_hz / self.outer_rate_hz
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1 or ratio > 10_000:
            raise bad("outer_rate_hz", f"the inner rate {self.inner_rate_hz:g} Hz divided by a whole number")
        if self.thrust_min_n < 0:
            raise bad("thrust_min_n", ">= 0")
        if self.thrust_max_n <= self.thrust_min_n:
            raise bad("thrust_max_n", f"> thrust_min_n = {self.thrust_min_n:g}")
        if self.hover_thrust_n is not None:
            if not (self.thrust_min_n <= self.hover_thrust_n <= self.thrust_max_n):
                raise bad("hover_thrust_n", f"within [thrust_min_n, thrust_max_n] = "
                          f"[{self.thrust_min_n:g}, {self.thrust_max_n:g}]")
            self._check_hover_reachable(self.hover_thrust_n)

    def _check_hover_reachable(self, hover_n: float) -> None:
        """The z integral alone must be able to carry the hover thrust (|Ki| * windup >= hover)."""
        if hover_n == 0.0:
            return
        reach = abs(self.z_inner_ki_n_per_m) * self.z_inner_windup_m
        if reach < hover_n:
            raise ConfigError(
                f"controller pi: z_inner_ki_n_per_m = {self.z_inner_ki_n_per_m:g} with z_inner_windup_m = "
                f"{self.z_inner_windup_m:g} can carry at most {reach:g} N, less than the hover thrust "
                f"{hover_n:.3g} N; raise |z_inner_ki_n_per_m| or z_inner_windup_m")


class CascadedPI:
    """The cascade for N environments (a :class:`landing.Controller`).

    Called at ``rate_hz`` (the inner rate) with the latest observation; the outer loops are
    recomputed on every ``decimation``-th call (50 Hz) and their set-points held in between.
    """

    def __init__(self, config: PIConfig, case: TrainingCase, n_envs: int, hover_thrust_n: float,
                 flare: SetpointLaw | None = None, gate: SetpointLaw | None = None,
                 deck: SetpointLaw | None = None) -> None:
        c = config
        self.flare = flare
        self.deck = deck  # the deck approach and the deck-tilt bound (SetpointLaw), or None: neither
        self.gate = gate  # the landing gate's law (SetpointLaw with gate_height_m > 0), or None
        self.time_s = np.zeros(n_envs)  # since each environment's reset (the gate's time budget)
        self.horizontal = np.zeros((n_envs, 4))  # the gate's filtered p_x, p_y, v_x, v_y
        self.config, self.n = c, n_envs
        self.rate_hz = float(c.inner_rate_hz)
        self.decimation = int(round(c.inner_rate_hz / c.outer_rate_hz))
        self._dt_inner = 1.0 / c.inner_rate_hz
        self._dt_outer = 1.0 / c.outer_rate_hz
        self.velocity_limit_m_s = c.velocity_limit_m_s if c.velocity_limit_m_s is not None else case.v_max_m_s
        self.attitude_limit_deg = (c.attitude_limit_deg if c.attitude_limit_deg is not None
                                   else math.degrees(case.theta_max_rad))
        self.yaw_rel_rad = c.yaw_rel_rad if c.yaw_rel_rad is not None else case.eval_yaw_rel_rad
        self.hover_thrust_n = hover_thrust_n
        vl, al = self.velocity_limit_m_s, self.attitude_limit_deg
        self.outer = [
            PID(PIDGains(kp=c.x_outer_kp_per_s, ki=c.x_outer_ki_per_s2, windup=c.x_outer_windup_m_times_s,
                         lower=-vl, upper=vl), n_envs),
            PID(PIDGains(kp=c.y_outer_kp_per_s, ki=c.y_outer_ki_per_s2, windup=c.y_outer_windup_m_times_s,
                         lower=-vl, upper=vl), n_envs),
            PID(PIDGains(kp=c.z_outer_kp_per_s, ki=c.z_outer_ki_per_s2, windup=c.z_outer_windup_m_times_s,
                         lower=-c.z_velocity_limit_m_s, upper=c.z_velocity_limit_m_s), n_envs),
        ]
        self.inner = [
            PID(PIDGains(kp=c.x_inner_kp_deg_per_m_s, ki=c.x_inner_ki_deg_per_m, windup=c.x_inner_windup_m,
                         lower=-al, upper=al), n_envs),
            PID(PIDGains(kp=c.y_inner_kp_deg_per_m_s, ki=c.y_inner_ki_deg_per_m, windup=c.y_inner_windup_m,
                         lower=-al, upper=al), n_envs),
            PID(PIDGains(kp=c.z_inner_kp_n_per_m_s, ki=c.z_inner_ki_n_per_m, windup=c.z_inner_windup_m,
                         lower=c.thrust_min_n, upper=c.thrust_max_n), n_envs),
        ]
        # the relative-velocity set-points (m/s, stability frame) the outer loops last produced
        self.velocity_setpoint_m_s = np.zeros((n_envs, 3))
        self._calls = 0
        self.reset(np.ones(n_envs, dtype=bool))

    @property
    def z_integral_at_reset(self) -> float:
        """The z inner integral after a reset: Ki * I = hover thrust."""
        ki = self.config.z_inner_ki_n_per_m
        return self.hover_thrust_n / ki if ki != 0.0 else 0.0

    def reset(self, mask: np.ndarray) -> None:
        """Clear the masked environments' loops; the z integral restarts at hover thrust."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise ConfigError(f"controller pi: reset mask must have shape ({self.n},), got {mask.shape}")
        for pid in self.outer:
            pid.reset(mask)
        self.inner[0].reset(mask)
        self.inner[1].reset(mask)
        self.inner[2].reset(mask, integral=self.z_integral_at_reset)
        self.velocity_setpoint_m_s[mask] = 0.0
        self.time_s[mask] = 0.0
        if mask.all():
            self._calls = 0  # the first call of an episode runs the outer loops
        # a partial reset keeps the shared 50 Hz tick: the reset rows hold a zero velocity
        # set-point for at most one inner period

    def __call__(self, rel: RelativeState, setpoints: Setpoints) -> Setpoints:
        """Set-points for the N environments from the latest relative state (see module doc)."""
        if self._calls % self.decimation == 0:
            for axis, pid in enumerate(self.outer):
                self.velocity_setpoint_m_s[:, axis] = pid(-rel.position_m[:, axis], self._dt_outer)
            if self.flare is not None:  # relative velocity (platform minus vehicle): descent is positive
                self.velocity_setpoint_m_s[:, 2] = -self.flare.v_z(rel.position_m[:, 2])
            if self.gate is not None:  # the gate's vertical profile; hold height (0) while it is closed
                self.horizontal = self.gate.filter_horizontal(self.horizontal, rel.position_m, rel.velocity_m_s,
                                                              self._dt_outer, self.time_s == 0.0)
                # relative velocity (platform minus vehicle) is minus the vehicle's v_z
                self.velocity_setpoint_m_s[:, 2] = -self.gate.vertical(-self.velocity_setpoint_m_s[:, 2],
                                                                       rel.position_m, rel.velocity_m_s, self.time_s,
                                                                       horizontal=self.horizontal)
            if self.deck is not None and self.deck.approaches:  # at least the deck approach's closing speed
                h = self.deck.height_m(rel.position_m[:, 2])
                self.velocity_setpoint_m_s[:, 2] = np.maximum(self.velocity_setpoint_m_s[:, 2],
                                                              self.deck.approach_closing_m_s(h, self.time_s))
        self._calls += 1
        self.time_s += self._dt_inner
        err = self.velocity_setpoint_m_s - rel.velocity_m_s
        pitch_deg = self.inner[0](err[:, 0], self._dt_inner)
        roll_deg = self.inner[1](err[:, 1], self._dt_inner)
        thrust_n = self.inner[2](err[:, 2], self._dt_inner)
        pitch_rad, roll_rad = np.radians(pitch_deg), np.radians(roll_deg)
        if self.deck is not None:
            pitch_rad, roll_rad = self.deck.deck_tilt(pitch_rad, roll_rad, rel)
        return Setpoints(roll_rad=roll_rad, pitch_rad=pitch_rad,
                         # what the cascade asks of the vertical motion (vehicle minus platform, up);
                         # informative only, the thrust below replaces the v_z PID
                         v_z_m_s=-self.velocity_setpoint_m_s[:, 2].copy(),
                         yaw_rel_rad=np.full(self.n, float(self.yaw_rel_rad)), thrust_n=thrust_n)


def make_pi(config: PIConfig, *, case: TrainingCase, n_envs: int, vehicle: VehicleParams | None = None,
            gravity_m_s2: float | None = None, **_: object) -> CascadedPI:
    """Build the cascade; ``vehicle`` and ``gravity_m_s2`` (if the core passes them) set the hover thrust."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ConfigError(f"controller pi: n_envs = {n_envs!r} must be an integer >= 1")
    mass = (vehicle or landing.HUMMINGBIRD).mass_kg
    k = mass / config.reference_mass_kg
    if k != 1.0:  # the vertical loop's gains and limits are in N, tuned for reference_mass_kg
        c = config
        config = dataclasses.replace(c, z_inner_kp_n_per_m_s=c.z_inner_kp_n_per_m_s * k,
                                     z_inner_ki_n_per_m=c.z_inner_ki_n_per_m * k, thrust_min_n=c.thrust_min_n * k,
                                     thrust_max_n=c.thrust_max_n * k)
    if config.hover_thrust_n is not None:
        hover = config.hover_thrust_n
    else:
        hover = mass * (gravity_m_s2 if gravity_m_s2 is not None else GRAVITY_M_S2)
        config._check_hover_reachable(hover)
    flare = gate = None
    body_half_m = (vehicle or landing.HUMMINGBIRD).collision_bottom_m
    if config.vertical_law == "flare":
        flare = SetpointLaw.derived(case, attitude_mean_samples=1, flare=True,
                                    deck_top_m=PlatformGeometry().top_height_m,
                                    vehicle_half_height_m=body_half_m, flare_height_m=config.flare_height_m)
    if config.landing_gate:
        gate = SetpointLaw.derived(case, attitude_mean_samples=1, flare=config.vertical_law == "flare", gate=True,
                                   deck_top_m=PlatformGeometry().top_height_m, vehicle_half_height_m=body_half_m,
                                   flare_height_m=config.flare_height_m, approach_s=config.gate_approach_s,
                                   gate_filter_s=config.gate_filter_s)
    deck = None
    if config.deck_approach_height_m or config.deck_tilt:
        deck = SetpointLaw.derived(case, attitude_mean_samples=1, flare=config.vertical_law == "flare",
                                   deck_top_m=PlatformGeometry().top_height_m, vehicle_half_height_m=body_half_m,
                                   flare_height_m=config.flare_height_m,
                                   approach_height_m=config.deck_approach_height_m or 0.0,
                                   deck_tilt=bool(config.deck_tilt), deck_tilt_height_m=config.deck_tilt_height_m)
    return CascadedPI(config, case, int(n_envs), hover, flare, gate, deck)


@landing.hookimpl
def landing_register_controllers(register):  # type: ignore[no-untyped-def]
    register("pi", PIConfig, make_pi,
             summary="cascaded PI baseline (position P, velocity PI), limits from the case")
