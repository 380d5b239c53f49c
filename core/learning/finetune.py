"""The 2D fine-tuning phase of ``--method finetune`` (:class:`FineTuner`): the evaluation's task,
learnt.

Both agent instances fly together as in the evaluation (the longitudinal one on the x
observations, the lateral one on the negated y observations, relative yaw turned to pi/4, v_z
-0.1 m/s, start anywhere in the fly zone) over the training platform, and every transition of
either instance updates the one set of tables. Rewards are the paper's per-axis shaping; the
terminal reward is the success reward for a touchdown on the platform and the failure reward
for a touchdown beside it, a missed platform, a fly-zone exit or a timeout. This is what the 1D
criterion cannot certify (FINDINGS.md: agents that pass it may land 20-50 %)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..case import TrainingCase
from ..errors import ConfigError
from ..types import Setpoints
from ..vehicle.simulated import SimulatedVehicle
from .reward import End, Reward

__all__ = ["FineTuner"]


class FineTuner:
    """The 2D fine-tuning phase for K seeds x E envs side by side (see the module docstring).

    Args:
        vehicle: a SimulatedVehicle with K * E environments at the case's agent rate.
        agents: one agent per seed (``act``, ``update``).
        rngs: one generator per seed (exploration, update coins, start positions).
    """

    def __init__(self, case: TrainingCase, vehicle: SimulatedVehicle, agents: list[Any], discretizer: Any,
                 envs_per_seed: int, rngs: list[np.random.Generator], epsilon: float) -> None:
        self.case, self.vehicle, self.agents, self.disc = case, vehicle, agents, discretizer
        self.k, self.e = len(agents), envs_per_seed
        self.n = n = self.k * self.e
        if vehicle.n != n:
            raise ConfigError(f"fine-tuning: the vehicle has {vehicle.n} environments, {self.k} seeds x {self.e} "
                              f"envs need {n}")
        self.group = np.repeat(np.arange(self.k), self.e)
        self.rngs, self.epsilon = rngs, epsilon
        self.rewards = [Reward(case, n), Reward(case, n)]  # longitudinal, lateral
        self.idx = np.full((2, n), case.n_theta, dtype=np.int64)  # pitch, roll grid indices
        self.state = np.zeros((2, n, 5), dtype=np.int64)
        self.settle = np.zeros(n, dtype=np.int64)
        self.active = np.zeros(n, dtype=bool)
        self.n_step = np.zeros(n, dtype=np.int64)
        self.max_steps = int(case.f_ag_hz * case.t_max_eval_s)
        self.episodes = np.zeros(self.k, dtype=np.int64)
        self.successes = np.zeros(self.k, dtype=np.int64)

    def _axes(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        obs, c = self.vehicle.observation, self.case
        out = []
        for axis, sign in ((0, 1.0), (1, -1.0)):
            out.append((np.clip(sign * obs.position_m[:, axis] / c.p_max_m, -1, 1),
                        np.clip(sign * obs.velocity_m_s[:, axis] / c.v_max_m_s, -1, 1),
                        np.clip(sign * obs.acceleration_m_s2[:, axis] / c.a_max_m_s2, -1, 1)))
        return out

    def _start(self, mask: np.ndarray) -> None:
        if not mask.any():
            return
        c, n = self.case, self.n
        pos = np.zeros((n, 3))
        pos[:, 2] = c.z_init_eval_m
        for g in np.unique(self.group[mask]):
            rows = mask & (self.group == g)
            pos[rows, :2] = self.rngs[g].uniform(-c.x_max_m, c.x_max_m, (int(rows.sum()), 2))
        self.vehicle.reset(mask, pos, 0.0, Setpoints.hold(n, c.v_z_ref_m_s, c.eval_yaw_rel_rad))
        self.idx[:, mask] = c.n_theta
        self.settle[mask] = self.vehicle.settle_intervals
        self.active[mask] = False
        self.n_step[mask] = 0

    def run(self, episodes_per_seed: np.ndarray) -> None:
        """Fly until seed g has finished ``episodes_per_seed[g]`` fine-tuning episodes."""
        c, veh = self.case, self.vehicle
        target = self.episodes + np.asarray(episodes_per_seed, dtype=np.int64)
        started = self.episodes.copy()
        live = started[self.group] < target[self.group]
        self._start(live)
        for g in range(self.k):
            started[g] += int((live & (self.group == g)).sum())
        sp = Setpoints.hold(self.n, c.v_z_ref_m_s, c.eval_yaw_rel_rad)
        grid, final = c.pitch_grid_rad, c.n_cs
        while (self.episodes < target).any():
            ready = self.active.copy()
            actions = np.full((2, self.n), 2, dtype=np.int64)
            for g in range(self.k):
                rows = ready & (self.group == g)
                if rows.any():
                    for ax in range(2):
                        actions[ax, rows] = self.agents[g].act(self.state[ax, rows], self.epsilon, self.rngs[g])
            delta = np.where(actions == 0, 1, np.where(actions == 1, -1, 0))
            self.idx = np.where(ready[None], np.clip(self.idx + delta, 0, 2 * c.n_theta), self.idx)
            sp.pitch_rad[:], sp.roll_rad[:] = grid[self.idx[0]], grid[self.idx[1]]
            veh.advance(sp)
            axes = self._axes()
            new = np.stack([self.disc.discretize(p, v, a, self.idx[ax], final) for ax, (p, v, a) in enumerate(axes)])
            settling = self.settle > 0
            self.settle[settling] -= 1
            now_ready = settling & (self.settle == 0)
            if now_ready.any():
                veh.begin_episode(now_ready)
                self.state[:, now_ready] = new[:, now_ready]
                for ax, (p, v, _a) in enumerate(axes):
                    self.rewards[ax].start(now_ready, p, v, grid[self.idx[ax]] / c.theta_max_rad, new[ax, :, 0])
                self.active |= now_ready
            if ready.any():
                ended = self._transition(ready, actions, new, axes)
                restart = np.zeros(self.n, dtype=bool)
                for i in np.flatnonzero(ended):
                    g = self.group[i]
                    if started[g] < target[g]:
                        restart[i] = True
                        started[g] += 1
                    else:
                        self.active[i] = False
                self._start(restart)

    def _transition(self, ready: np.ndarray, actions: np.ndarray, new: np.ndarray, axes: list) -> np.ndarray:
        c, veh = self.case, self.vehicle
        self.n_step[ready] += 1
        pos = veh.vehicle_state().position_m
        td = veh.touchdown
        on = np.zeros(self.n, dtype=bool)
        if td.happened.any():
            err = td.offset_xy_m()
            on = td.happened & (np.abs(err) <= c.platform_size_m / 2).all(axis=1)
        drop = veh.floor_drop_m()
        failed = (veh.diverged | (td.happened & ~on) | (pos[:, 2] < c.h_min_eval_m - (0.0 if drop is None else drop))
                  | (np.abs(pos[:, 0]) >= c.x_max_m) | (np.abs(pos[:, 1]) >= c.x_max_m)
                  | (self.n_step >= self.max_steps))
        end = np.where(on, End.SUCCESS, np.where(failed, End.FLY_ZONE, End.NONE))  # FLY_ZONE: the failure reward
        end = np.where(ready, end, End.NONE)
        done = end != End.NONE
        for ax, (p, v, _a) in enumerate(axes):
            h = c.pitch_grid_rad[self.idx[ax]] / c.theta_max_rad
            r = self.rewards[ax](p, v, h, self.state[ax, :, 0], new[ax, :, 0], end, ready)
            for g in range(self.k):
                rows = ready & (self.group == g)
                if rows.any():
                    self.agents[g].update(self.state[ax, rows], actions[ax, rows], r[rows], new[ax, rows],
                                          np.ones(int(rows.sum()), dtype=bool), self.rngs[g], done=done[rows])
        self.state = np.where(ready[None, :, None], new, self.state)
        ended = ready & done
        for g in range(self.k):
            rows = ended & (self.group == g)
            self.episodes[g] += int(rows.sum())
            self.successes[g] += int((rows & on).sum())
        return ended
