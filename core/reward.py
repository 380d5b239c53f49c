"""The paper's reward and its termination rules (METHOD.md sections 4 and 5.6), vectorised.

All shaping is in normalised units. For a non-terminal agent step from s_t (step i) to s_t+1
(step i'), with P = |p_x|, V = |v_x|, H = |theta_ref| / theta_max, L_v = v_lim[i'] and
dt = 1 / f_ag:

    r = clip(w_p (P_t - P_t-1), +-|w_p| L_v dt) + clip(w_v (V_t - V_t-1), +-|w_v| dt)
        + L_v w_theta (H_t - H_t-1) + w_dur dt L_v + r_cs

with r_cs = w_suc r_max(i') when moving to a finer step, w_fail r_max(i') when falling back.
A terminal step carries only its terminal value, scaled with r_max of the step of s_t:
timeout and fly-zone exit w_fail r_max, success w_suc r_max, minimum altitude and contact 0.
"""

from __future__ import annotations

import enum

import numpy as np

from .case import TrainingCase

__all__ = ["End", "Reward", "basis_end"]


class End(enum.IntEnum):
    """Why an episode ended (0: it did not). Order of the checks: as listed."""

    NONE = 0
    TIMEOUT = 1
    FLY_ZONE = 2
    SUCCESS = 3
    MIN_ALTITUDE = 4
    TOUCHDOWN = 5
    DIVERGED = 6


class Reward:
    """Stateful reward of N environments: keeps the t-1 values and r_max of the last call."""

    def __init__(self, case: TrainingCase, n_envs: int) -> None:
        self.case = case
        w = case.weights
        self.w = w
        self.dt = case.agent_dt_s
        self.v_lim = case.v_lim
        self.r_max_table = case.r_max
        self.prev = np.zeros((n_envs, 3))  # P, V, H of the previous call
        self.r_max_prev = np.zeros(n_envs)

    def start(self, mask: np.ndarray, p: np.ndarray, v: np.ndarray, h: np.ndarray, step: np.ndarray) -> None:
        """The call at the end of reset: stores the t-1 values, result discarded."""
        self.prev[mask, 0] = np.abs(p[mask])
        self.prev[mask, 1] = np.abs(v[mask])
        self.prev[mask, 2] = np.abs(h[mask])
        self.r_max_prev[mask] = self.r_max_table[step[mask]]

    def __call__(self, p: np.ndarray, v: np.ndarray, h: np.ndarray, step_prev: np.ndarray,
                 step_new: np.ndarray, end: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Rewards (N,) for the masked environments; updates the stored values of the
        non-terminal ones. ``end`` holds :class:`End` codes."""
        w, dt = self.w, self.dt
        lv = self.v_lim[step_new]
        r_max_new = self.r_max_table[step_new]
        P, V, H = np.abs(p), np.abs(v), np.abs(h)
        r_p = np.clip(w.w_p * (P - self.prev[:, 0]), -abs(w.w_p) * lv * dt, abs(w.w_p) * lv * dt)
        r_v = np.clip(w.w_v * (V - self.prev[:, 1]), -abs(w.w_v) * dt, abs(w.w_v) * dt)
        r_theta = lv * w.w_theta * (H - self.prev[:, 2])
        r_dur = w.w_dur * dt * lv
        r_cs = np.where(step_new > step_prev, w.w_suc * r_max_new,
                        np.where(step_new < step_prev, w.w_fail * r_max_new, 0.0))
        shaped = r_p + r_v + r_theta + r_dur + r_cs
        terminal = np.select(
            [end == End.TIMEOUT, end == End.FLY_ZONE, end == End.SUCCESS, end == End.DIVERGED],
            [w.w_fail * self.r_max_prev, w.w_fail * self.r_max_prev, w.w_suc * self.r_max_prev,
             w.w_fail * self.r_max_prev], 0.0)
        reward = np.where(end == End.NONE, shaped, terminal)
        upd = mask & (end == End.NONE)
        self.prev[upd, 0] = P[upd]
        self.prev[upd, 1] = V[upd]
        self.prev[upd, 2] = H[upd]
        self.r_max_prev[upd] = r_max_new[upd]
        return np.where(mask, reward, 0.0)


def basis_end(case: TrainingCase, n_step: np.ndarray, position_m: np.ndarray, success: np.ndarray,
              touchdown: np.ndarray, diverged: np.ndarray) -> np.ndarray:
    """End codes of the 1D basis task, checked in the authors' order (METHOD.md 5.6): timeout,
    fly-zone exit in x then y (the vehicle's absolute position), success, minimum altitude,
    platform contact. A diverged simulation ends first."""
    return np.select(
        [diverged, n_step >= case.steps_per_train_episode, np.abs(position_m[:, 0]) >= case.x_max_m,
         np.abs(position_m[:, 1]) >= case.x_max_m, success, position_m[:, 2] < case.h_min_train_m, touchdown],
        [End.DIVERGED, End.TIMEOUT, End.FLY_ZONE, End.FLY_ZONE, End.SUCCESS, End.MIN_ALTITUDE, End.TOUCHDOWN],
        End.NONE)


def basis_success(case: TrainingCase, counter: np.ndarray, state: np.ndarray, latest_step: np.ndarray | int) -> np.ndarray:
    """Success of the basis task: more than int(f_ag * 1 s) consecutive transitions without a
    step change, in the latest step, and now in its goal cell (p_d = v_d = 1) (A8)."""
    return ((counter > case.success_counter_threshold) & (state[:, 0] == latest_step)
            & (state[:, 1] == 1) & (state[:, 2] == 1))
