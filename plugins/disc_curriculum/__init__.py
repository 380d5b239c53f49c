"""The paper's curriculum discretizer (METHOD.md section 2), vectorised over N.

A normalised observation x in {p, v, a} belongs to the highest curriculum step whose closed
interval [-lim_i, +lim_i] contains it; the state's step is the minimum over the three. Inside
step c with limit L and goal G = ratio L, x maps to 0 on [-L, -G), 1 on [-G, +G] (both borders
inclusive) and 2 on (+G, +L]. Goal ratios: the latest step uses beta (beta sigma_a for a);
earlier steps use the next step's limits (sigma^2, sigma, sigma_a), so reaching an earlier
step's goal means moving up a step. The set-point index i_theta completes the state
(c, p_d, v_d, a_d, i_theta): 27 x (2 n_theta + 1) states and 3 actions per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

import landing
from landing import ConfigError

__all__ = ["CurriculumConfig", "CurriculumDiscretizer"]


@dataclass(frozen=True, kw_only=True)
class CurriculumConfig:
    """Discretizer settings beyond the case: the set-point grid tolerance (rad)."""

    pitch_tolerance_rad: float = 1e-5

    def __post_init__(self) -> None:
        if not self.pitch_tolerance_rad > 0:
            raise ConfigError(f"discretizer curriculum: pitch_tolerance_rad = {self.pitch_tolerance_rad} must be > 0")


class CurriculumDiscretizer:
    """Maps normalised (p, v, a) and the pitch set-point to (c, p_d, v_d, a_d, i_theta)."""

    def __init__(self, case: landing.TrainingCase, config: CurriculumConfig = CurriculumConfig()) -> None:
        self.case, self.config = case, config
        self.n_steps = case.n_steps
        self.n_pitch = 2 * case.n_theta + 1
        self.state_shape = (self.n_steps, 3, 3, 3, self.n_pitch)
        self.lims = np.stack([case.p_lim, case.v_lim, case.a_lim])  # (3, n_steps)
        ratio_latest = np.array([case.beta, case.beta, case.beta * case.sigma_a])
        # goals[row, k, j]: row 1 = step j is the latest (beta rule), row 0 = an earlier step, whose
        # p and v goals ARE the next step's limits (exactly, so reaching them means moving up)
        nxt = np.concatenate([self.lims[:, 1:], self.lims[:, -1:] * np.array([[case.sigma ** 2], [case.sigma], [1.0]])],
                             axis=1)
        earlier = np.stack([nxt[0], nxt[1], case.sigma_a * self.lims[2]])
        self._goals = np.stack([earlier, ratio_latest[:, None] * self.lims])  # (2, 3, n_steps)
        self._grid = case.pitch_grid_rad

    def step_of(self, obs: np.ndarray, latest_step: int) -> np.ndarray:
        """(N, 3) normalised (p, v, a) -> (N,) curriculum step of each state."""
        lims = self.lims[:, : latest_step + 1]  # (3, k)
        inside = np.abs(obs)[:, :, None] <= lims[None]  # (N, 3, k)
        per_obs = inside.sum(axis=2) - 1
        return np.maximum(per_obs.min(axis=1), 0)

    def goal_and_limit(self, step: np.ndarray, latest_step: int) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) goal half-widths G and limits L of the given steps."""
        lim = self.lims[:, step].T  # (N, 3)
        goal = self._goals[(step == latest_step).astype(int), :, step]  # (N, 3)
        return goal, lim

    def pitch_index(self, pitch_rad: np.ndarray) -> np.ndarray:
        """Index of each set-point on the grid {-theta_max + k dtheta}; off-grid is an error."""
        pitch = np.asarray(pitch_rad, dtype=float)
        d = np.abs(pitch[:, None] - self._grid[None])
        idx = d.argmin(axis=1)
        if np.any(d[np.arange(len(idx)), idx] > self.config.pitch_tolerance_rad):
            raise ConfigError("set-point not on the discrete grid; agent set-points move in "
                              "steps of delta_theta within +-theta_max")
        return idx

    def discretize(self, p: np.ndarray, v: np.ndarray, a: np.ndarray, pitch_index: np.ndarray,
                   latest_step: int) -> np.ndarray:
        """Normalised p, v, a (N,) and set-point indices (N,) -> (N, 5) int64 states."""
        if not 0 <= latest_step < self.n_steps:
            raise ConfigError(f"latest_step = {latest_step} outside 0..{self.n_steps - 1}")
        f = np.ascontiguousarray
        p, v, a = f(p, dtype=float), f(v, dtype=float), f(a, dtype=float)
        out = np.empty((p.shape[0], 5), dtype=np.int64)
        _discretize_kernel(p, v, a, f(pitch_index, dtype=np.int64), int(latest_step), self.lims, self._goals, out)
        return out


@numba.njit(cache=True)
def _discretize_kernel(p, v, a, pitch_index, latest, lims, goals, out):
    for i in range(p.shape[0]):
        obs = (p[i], v[i], a[i])
        step = latest
        for k in range(3):
            # highest step whose closed interval contains the value (limits are nested)
            c = -1
            for j in range(latest + 1):
                if abs(obs[k]) <= lims[k, j]:
                    c = j
            if c < step:
                step = c
        if step < 0:
            step = 0
        row = 1 if step == latest else 0
        out[i, 0] = step
        for k in range(3):
            goal = goals[row, k, step]
            x = obs[k]
            # 0 on [-L, -G), 1 on [-G, +G] (both borders inclusive), 2 on (+G, +L]
            out[i, 1 + k] = 0 if x < -goal else (2 if x > goal else 1)
        out[i, 4] = pitch_index[i]


def make_curriculum(config: CurriculumConfig, *, case: landing.TrainingCase, **_: object) -> CurriculumDiscretizer:
    return CurriculumDiscretizer(case, config)


@landing.hookimpl
def landing_register_discretizers(register):  # type: ignore[no-untyped-def]
    register("curriculum", CurriculumConfig, make_curriculum,
             summary="the paper's multi-resolution curriculum discretization (3 cells per observation)")
