"""A trained agent pair flown as a controller (METHOD.md 8.1): the longitudinal instance on the
x observations sets the pitch, the lateral instance on the negated y observations sets the
roll, both on the same tables, each with its own curriculum-step index."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..case import G_FORMULA_M_S2 as G, TrainingCase
from ..errors import ConfigError
from ..types import RelativeState, Setpoints
from .descent import PAPER_LAW, SetpointLaw
from .vertical import VerticalPilot

__all__ = ["AgentController", "PolicyController", "agent_controller", "landing_observation"]


def landing_observation(rel: RelativeState) -> np.ndarray:
    """(N, 10) float32: relative position, velocity, acceleration (stability frame, SI) and
    relative yaw: the observation of ``landing/Landing-v0``."""
    return np.concatenate([rel.position_m, rel.velocity_m_s, rel.acceleration_m_s2, rel.yaw_rad[:, None]],
                          axis=1).astype(np.float32)


class PolicyController:
    """An agent with continuous attitude actions (``agent.continuous_actions(obs)``: (N, 10)
    observations of ``landing/Landing-v0`` -> (N, 2) roll, pitch in [-1, 1] x theta_max) flown as
    a controller, as the env flies it: the loop's v_z (or the law's flare) and relative yaw."""

    def __init__(self, agent: Any, case: TrainingCase, n_envs: int, law: SetpointLaw = PAPER_LAW) -> None:
        self.agent, self.case, self.n, self.law = agent, case, n_envs, law
        self.rate_hz = case.f_ag_hz

    def reset(self, mask: np.ndarray) -> None:
        if hasattr(self.agent, "reset"):
            self.agent.reset(np.asarray(mask, dtype=bool))

    def __call__(self, rel: RelativeState, setpoints: Setpoints) -> Setpoints:
        a = np.clip(np.asarray(self.agent.continuous_actions(landing_observation(rel)), dtype=float).reshape(self.n, 2),
                    -1.0, 1.0) * self.case.theta_max_rad
        v_z = self.law.v_z(rel.position_m[:, 2]) if self.law.flare else setpoints.v_z_m_s
        pitch, roll = self.law.deck_tilt(a[:, 1], a[:, 0], rel)
        return Setpoints(roll, pitch, v_z, setpoints.yaw_rel_rad)


def agent_controller(agent: Any, discretizer: Any, case: TrainingCase, n_envs: int,
                     law: SetpointLaw = PAPER_LAW) -> Any:
    """The controller that flies ``agent``: :class:`PolicyController` for an agent with
    ``continuous_actions`` (deep RL agents), else the tables' :class:`AgentController`."""
    if hasattr(agent, "continuous_actions"):
        return PolicyController(agent, case, n_envs, law)
    return AgentController(agent, discretizer, case, n_envs, law)


class AgentController:
    """Two instances of one agent's tables as a controller (METHOD.md 8.1): the longitudinal
    one commands pitch from the x observations, the lateral one roll from the negated y
    observations; greedy, each with its own curriculum-step selection on the final step.

    ``law`` (:class:`landing.learning.descent.SetpointLaw`) turns the decisions into set-points:
    the paper's (default) flies the grid values as chosen and the loop's constant v_z; the
    robust method's averages the attitude set-points and flares (docs/METHOD_VERTICAL.md).

    With a capture recomputed above the agent's rate (``law.capture_rate_hz``) the controller
    ticks at that rate: the agent decides on the ticks where 1 / f_ag of the controller's time
    has passed since its last decision (one clock for all environments; a partial reset joins
    the next decision) and its set-point is held between; the capture and the deck-tilt bound
    read every tick's observation, or with ``law.capture_mean_samples`` = k > 1 the mean of the
    last k ticks', recomputed every k ticks and held between (one clock as well; the deck-tilt
    bound then reads each tick's observation but for its yield off the deck's centre, which
    reads the held mean's position)."""

    def __init__(self, agent: Any, discretizer: Any, case: TrainingCase, n_envs: int,
                 law: SetpointLaw = PAPER_LAW) -> None:
        self.agent, self.disc, self.case, self.n = agent, discretizer, case, n_envs
        self.agent_rate_hz = case.f_ag_hz
        # the capture at its own rate: the controller ticks at it, the agent at its own (class docstring)
        self.fast = law.captures and law.capture_rate_hz > 0
        if self.fast and law.capture_rate_hz < case.f_ag_hz:
            raise ConfigError(f"capture_rate_hz = {law.capture_rate_hz:g} is below the agent's {case.f_ag_hz:.3g} Hz: "
                              f"set 0 (the agent's rate) or at least {case.f_ag_hz:.3g}, e.g. 100")
        self.rate_hz = law.capture_rate_hz if self.fast else case.f_ag_hz
        self._clock_s, self._next_s = 0.0, 0.0  # the controller's time and the agent's next decision
        # the agent's last set-point before the capture: pitch, roll, v_z (NaN: none yet since a reset)
        # and the law's filtered height (where the law filters it)
        self._held = np.zeros((4, n_envs))
        self._held[2] = np.nan
        # the capture from the mean of k ticks: the sums of p and v, their count, the held capture
        # (pitch, roll, where it acts) and the ticks since the clock's start
        self._sums, self._count = np.zeros((3, n_envs, 3)), np.zeros(n_envs)  # p, v, set-point (pitch, roll, -)
        self._capture = np.zeros((3, n_envs))
        self._capture_xy = np.full((n_envs, 2), np.nan)  # the position the held capture acted on
        self._ticks = 0
        self.grid = case.pitch_grid_rad
        self.final = case.n_cs
        self.idx = np.full((2, n_envs), case.n_theta, dtype=np.int64)  # pitch, roll
        self.law = law
        # the last K attitude set-points (pitch, roll) of each environment, newest first
        self._recent = np.zeros((law.attitude_mean_samples, 2, n_envs))
        self.time_s = np.zeros(n_envs)  # since each environment's reset (the gate's time budget)
        self.height_m = np.zeros(n_envs)  # the law's (filtered) height above the touchdown height
        self.horizontal = np.zeros((n_envs, 4))  # the gate's (filtered) p_x, p_y, v_x, v_y
        vertical = getattr(agent, "vertical", None)  # a learned vertical axis (landing.learning.vertical)
        self.vertical = (VerticalPilot(vertical[0], vertical[1], n_envs, self.agent_rate_hz)
                         if vertical is not None and law.sets_vertical else None)

    def reset(self, mask: np.ndarray) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.idx[:, mask] = self.case.n_theta
        self._recent[:, :, mask] = 0.0
        self.time_s[mask] = 0.0
        if self.vertical is not None:
            self.vertical.reset(mask)
        if self.fast:
            self._held[:, mask] = 0.0
            self._held[2, mask] = np.nan
            self._sums[:, mask], self._count[mask], self._capture[:, mask] = 0.0, 0.0, 0.0
            self._capture_xy[mask] = np.nan
            if mask.all():
                self._clock_s, self._next_s, self._ticks = 0.0, 0.0, 0

    def axis_states(self, rel: RelativeState, axis: int, sign: float, which: int) -> np.ndarray:
        """The discretized states one instance sees (x: sign 1, y: sign -1)."""
        c = self.case
        p = np.clip(sign * rel.position_m[:, axis] / c.p_max_m, -1, 1)
        v = np.clip(sign * rel.velocity_m_s[:, axis] / c.v_max_m_s, -1, 1)
        a = np.clip(sign * rel.acceleration_m_s2[:, axis] / c.a_max_m_s2, -1, 1)
        return self.disc.discretize(p, v, a, self.idx[which], self.final)

    def _axis(self, rel: RelativeState, axis: int, sign: float, which: int) -> None:
        c = self.case
        states = self.axis_states(rel, axis, sign, which)
        action = self.agent.greedy(states)
        delta = np.where(action == 0, 1, np.where(action == 1, -1, 0))
        self.idx[which] = np.clip(self.idx[which] + delta, 0, 2 * c.n_theta)

    def __call__(self, rel: RelativeState, setpoints: Setpoints) -> Setpoints:
        if not self.fast:
            pitch, roll, v_z, filtered = self._decide(rel, setpoints)
            pitch, roll = self._shape(pitch, roll, rel, filtered)
            return Setpoints(roll, pitch, v_z, setpoints.yaw_rel_rad)
        if self._clock_s >= self._next_s - 1e-9:  # the agent's decision tick
            pitch, roll, v_z, filtered = self._decide(rel, setpoints)
            self._held[0], self._held[1], self._held[2] = pitch, roll, v_z
            if filtered is not None:
                self._held[3] = filtered
            self._next_s += 1.0 / self.agent_rate_hz
        self._clock_s += 1.0 / self.rate_hz
        filtered = self._held[3] if self.law.levels or self.law.gated else None  # as _decide reads it
        if self.law.capture_mean_samples > 1:
            pitch, roll = self._mean_capture(rel, filtered)
        else:
            pitch, roll = self._shape(self._held[0], self._held[1], rel, filtered)
        v_z = np.where(np.isnan(self._held[2]), setpoints.v_z_m_s, self._held[2])
        return Setpoints(roll, pitch, v_z, setpoints.yaw_rel_rad)

    def _mean_capture(self, rel: RelativeState, filtered: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The held set-point under the capture from the mean of k ticks' observations
        (recomputed on every k-th tick, advanced to the middle of the hold ahead: the position by
        the mean velocity, the velocity by the acceleration of the mean set-point flown over the
        window), then the deck-tilt bound on this tick's observation, its yield off the deck's
        centre reading the held capture's position (the mean, not the tick's noise)."""
        law, k = self.law, self.law.capture_mean_samples
        self._sums[0] += rel.position_m
        self._sums[1] += rel.velocity_m_s
        self._count += 1.0
        self._ticks += 1
        if self._ticks % k == 0:
            n = np.maximum(self._count, 1.0)[:, None]
            v = self._sums[1] / n
            # the mean is (n - 1) / 2 ticks old and the set-point is held for the next k - 1:
            # advanced to the middle of its hold, the position by the velocity, the velocity by the
            # acceleration g tan(tilt) of the mean set-point flown over the window (relative:
            # platform minus vehicle; pitch +x, roll -y)
            ahead_s = ((n - 1.0) / 2.0 + (k - 1.0) / 2.0) / self.rate_hz
            tilt = self._sums[2][:, :2] / n
            a = np.stack([-G * np.tan(tilt[:, 0]), G * np.tan(tilt[:, 1]), np.zeros(len(v))], axis=1)
            p = self._sums[0] / n + v * ahead_s + 0.5 * a * ahead_s ** 2
            v = v + a * ahead_s
            self._capture[0], self._capture[1], low = law.capture_setpoint(p, v, filtered)
            self._capture[2] = low
            self._capture_xy[:] = p[:, :2]
            self._sums[:], self._count[:] = 0.0, 0.0
        low = self._capture[2] > 0
        pitch = np.where(low, self._capture[0], self._held[0])
        roll = np.where(low, self._capture[1], self._held[1])
        if law.bounds_deck_tilt:  # its yield off the centre reads the position the capture acted on
            xy = np.where(np.isnan(self._capture_xy), np.asarray(rel.position_m)[:, :2], self._capture_xy)
            pitch, roll = law.deck_tilt(pitch, roll, rel, filtered, offset_xy_m=xy)
        self._sums[2][:, 0] += pitch
        self._sums[2][:, 1] += roll
        return pitch, roll

    def _shape(self, pitch: np.ndarray, roll: np.ndarray, rel: RelativeState,
               filtered: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The capture and the deck-tilt bound on the agent's attitude set-point."""
        law = self.law
        if law.captures:
            pitch, roll = law.capture(pitch, roll, rel.position_m, rel.velocity_m_s, filtered)
        if law.bounds_deck_tilt:
            pitch, roll = law.deck_tilt(pitch, roll, rel, filtered)
        return pitch, roll

    def _decide(self, rel: RelativeState, setpoints: Setpoints) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray | None]:
        """One agent step: the agent's attitude set-point before the capture, the vertical
        set-point, and the law's filtered height (None: the law reads the observed one)."""
        law = self.law
        dt = 1.0 / self.agent_rate_hz
        z = rel.position_m[:, 2]
        if law.levels or law.gated:
            self.height_m = law.filter_height(self.height_m, z, setpoints.v_z_m_s, dt, self.time_s == 0.0)
        if law.gated:
            self.horizontal = law.filter_horizontal(self.horizontal, rel.position_m, rel.velocity_m_s, dt,
                                                    self.time_s == 0.0)
        old = self.idx.copy() if law.levels and law.level_index else None
        self._axis(rel, 0, 1.0, 0)
        self._axis(rel, 1, -1.0, 1)
        if old is not None:
            self.idx = law.level_indices(self.idx, old, self.grid, self.case.n_theta, z, self.height_m)
        pitch, roll = self.grid[self.idx[0]], self.grid[self.idx[1]]
        if law.attitude_mean_samples > 1:
            self._recent = np.roll(self._recent, 1, axis=0)
            self._recent[0, 0], self._recent[0, 1] = pitch, roll
            pitch, roll = self._recent[:, 0].mean(axis=0), self._recent[:, 1].mean(axis=0)
        if law.levels and not law.level_index:
            pitch, roll = law.level(pitch, roll, z, self.height_m)
        filtered = self.height_m if law.levels or law.gated else None  # else the observed height
        closing = (self.vertical.closing(rel, law.height_m(z) if filtered is None else filtered, self.time_s)
                   if self.vertical is not None else None)
        v_z = (law.vertical(setpoints.v_z_m_s, rel.position_m, rel.velocity_m_s, self.time_s, filtered,
                            self.horizontal, closing_m_s=closing)
               if law.sets_vertical else setpoints.v_z_m_s)
        self.time_s += dt
        return pitch, roll, np.array(v_z, dtype=float, copy=True), filtered
