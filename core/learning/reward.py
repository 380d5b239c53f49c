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

import numba
import numpy as np

from ..case import TrainingCase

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


@numba.njit(cache=True)
def _reward_kernel(p, v, h, step_prev, step_new, end, mask, prev, r_max_prev, v_lim, r_max_table, w, dt, out):
    # w: w_p, w_v, w_theta, w_dur, w_suc, w_fail
    for i in range(p.shape[0]):
        if not mask[i]:
            out[i] = 0.0
            continue
        e = end[i]
        if e != 0:
            if e == 1 or e == 2 or e == 6:  # timeout, fly-zone exit, diverged
                out[i] = w[5] * r_max_prev[i]
            elif e == 3:  # success
                out[i] = w[4] * r_max_prev[i]
            else:  # minimum altitude, touchdown
                out[i] = 0.0
            continue
        lv = v_lim[step_new[i]]
        r_max_new = r_max_table[step_new[i]]
        P, V, H = abs(p[i]), abs(v[i]), abs(h[i])
        lim_p = abs(w[0]) * lv * dt
        r_p = min(max(w[0] * (P - prev[i, 0]), -lim_p), lim_p)
        lim_v = abs(w[1]) * dt
        r_v = min(max(w[1] * (V - prev[i, 1]), -lim_v), lim_v)
        r_theta = lv * w[2] * (H - prev[i, 2])
        r_dur = w[3] * dt * lv
        r_cs = 0.0
        if step_new[i] > step_prev[i]:
            r_cs = w[4] * r_max_new
        elif step_new[i] < step_prev[i]:
            r_cs = w[5] * r_max_new
        out[i] = r_p + r_v + r_theta + r_dur + r_cs
        prev[i, 0] = P
        prev[i, 1] = V
        prev[i, 2] = H
        r_max_prev[i] = r_max_new


class Reward:
    """Stateful reward of N environments: keeps the t-1 values and r_max of the last call."""

    def __init__(self, case: TrainingCase, n_envs: int) -> None:
        self.case = case
        w = case.weights
        self.w = w
        self._w = np.array([w.w_p, w.w_v, w.w_theta, w.w_dur, w.w_suc, w.w_fail])
        self.dt = case.agent_dt_s
        self.v_lim = case.v_lim
        self.r_max_table = case.r_max
        self.prev = np.zeros((n_envs, 3))  # P, V, H of the previous call
        self.r_max_prev = np.zeros(n_envs)
        self._out = np.zeros(n_envs)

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
        f = np.ascontiguousarray
        _reward_kernel(f(p, dtype=float), f(v, dtype=float), f(h, dtype=float), f(step_prev, dtype=np.int64),
                       f(step_new, dtype=np.int64), f(end, dtype=np.int64), f(mask, dtype=np.bool_), self.prev,
                       self.r_max_prev, self.v_lim, self.r_max_table, self._w, self.dt, self._out)
        return self._out.copy()


@numba.njit(cache=True)
def _basis_end_kernel(n_step, n_ep, pos, success, touchdown, diverged, x_max, h_min, out):
    for i in range(pos.shape[0]):
        if diverged[i]:
            out[i] = 6
        elif n_step[i] >= n_ep:
            out[i] = 1
        elif abs(pos[i, 0]) >= x_max or abs(pos[i, 1]) >= x_max:
            out[i] = 2
        elif success[i]:
            out[i] = 3
        elif pos[i, 2] < h_min:
            out[i] = 4
        elif touchdown[i]:
            out[i] = 5
        else:
            out[i] = 0


def basis_end(case: TrainingCase, n_step: np.ndarray, position_m: np.ndarray, success: np.ndarray,
              touchdown: np.ndarray, diverged: np.ndarray, floor_drop_m: np.ndarray | None = None) -> np.ndarray:
    """End codes of the 1D basis task, checked in the authors' order (METHOD.md 5.6): timeout,
    fly-zone exit in x then y (the vehicle's absolute position), success, minimum altitude,
    platform contact. A diverged simulation ends first. ``floor_drop_m`` (N,): the minimum
    altitude moves down by it (a deck below the level one's top: :func:`landing.deck.floor_drop_m`)."""
    out = np.zeros(len(n_step), dtype=np.int64)
    f = np.ascontiguousarray
    if floor_drop_m is not None:
        position_m = np.array(position_m, dtype=float)
        position_m[:, 2] += floor_drop_m
    _basis_end_kernel(f(n_step, dtype=np.int64), case.steps_per_train_episode, f(position_m, dtype=float),
                      f(success, dtype=np.bool_), f(touchdown, dtype=np.bool_), f(diverged, dtype=np.bool_),
                      case.x_max_m, case.h_min_train_m, out)
    return out


def basis_success(case: TrainingCase, counter: np.ndarray, state: np.ndarray, latest_step: np.ndarray | int) -> np.ndarray:
    """Success of the basis task: more than int(f_ag * 1 s) consecutive transitions without a
    step change, in the latest step, and now in its goal cell (p_d = v_d = 1) (A8)."""
    return ((counter > case.success_counter_threshold) & (state[:, 0] == latest_step)
            & (state[:, 1] == 1) & (state[:, 2] == 1))
