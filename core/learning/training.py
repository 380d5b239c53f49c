"""The curriculum training loop (METHOD.md section 5), batched over environments and seeds.

The 1D basis task: longitudinal only, roll held at 0, y0 = 0, z_init 4 m, v_z -0.1 m/s,
relative yaw 0. Per curriculum step k: episodes until ``success_needed`` of the last
``success_window`` episodes succeed; epsilon from the step-0 schedule (0 in later steps);
training also updates the slices of earlier steps whenever their states are visited.

N = seeds x envs_per_seed environments step together; each seed has its own tables, RNG,
episode counter and curriculum progress. With one env per seed the algorithm is the paper's.
"""

from __future__ import annotations

import enum
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..case import TrainingCase
from ..errors import ConfigError
from ..randomize import RandomizeConfig, Randomizer
from ..types import Setpoints
from ..vehicle.simulated import SimulatedVehicle
from .methods import Method, MethodConfig
from .reward import End, Reward, basis_end, basis_success

__all__ = ["CurriculumMode", "SeedBatching", "TrainConfig", "SeedProgress", "Trainer", "EPISODE_FIELDS"]


class CurriculumMode(enum.Enum):
    """The paper's ablation: how curriculum steps are trained."""

    SEQUENTIAL = "sequential"  # one step after another, the new slice copied and scaled
    NO_TRANSFER = "no-transfer"  # one step after another, the new slice from zero
    SIMULTANEOUS = "simultaneous"  # all steps at once from zero, one training run


class SeedBatching(enum.Enum):
    """Which seeds share a simulator while they train (``[train] batching``)."""

    # every seed's environments in one simulator, stepped together until the last seed is done
    # (the paper's method; its pinned numbers are from it). The engine couples the batch
    # numerically (MuJoCo chooses its solver's warm start from the cost over every contact in
    # the model), so a seed's tables depend, in the last bits and then chaotically, on the others.
    JOINT = "joint"
    # every seed in a simulator of its own, in a worker process when there are several
    # (``--workers``): a seed's training depends on its seed and the config only, whatever else
    # is trained beside it and on how many processes, and no simulator steps a finished seed
    PER_SEED = "per-seed"


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Curriculum bookkeeping shared by every agent.

    Attributes:
        curriculum: sequential (paper), no-transfer or simultaneous (ablations).
        eps_hold_episodes, eps_end_episode, eps_final: step-0 schedule: epsilon 1 until
            episode 800, linear to 0.01 at episode 2000, then 0.01.
        later_steps_epsilon: epsilon of every episode of later steps (A10: 0).
        success_window, success_needed: a step ends at 96 successes in the last 100 episodes.
        max_episodes_per_step: hard cap per step (50,000).
        envs_per_seed: environments sharing one agent's tables (batch training).
        method: ``paper`` (this curriculum, nothing else) or an improved method of
            :mod:`landing.learning.methods`, whose settings are ``method_options``.
        randomize: per-episode draws of conditions (``[train.randomize]``, see
            :mod:`landing.randomize`); empty: off, the paper's training bit for bit.
        batching: ``joint`` (one simulator for all seeds) or ``per-seed`` (:class:`SeedBatching`).
        attitude_mean_samples: the vehicle flies the mean of the agent's last K pitch set-points
            (as :class:`landing.descent.SetpointLaw` does in the 2D landing); 1: the paper's.
    """

    curriculum: CurriculumMode = CurriculumMode.SEQUENTIAL
    eps_hold_episodes: int = 800
    eps_end_episode: int = 2000
    eps_final: float = 0.01
    later_steps_epsilon: float = 0.0
    success_window: int = 100
    success_needed: int = 96
    max_episodes_per_step: int = 50_000
    envs_per_seed: int = 1
    method: Method = Method.PAPER
    method_options: MethodConfig = field(default_factory=MethodConfig)
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)
    batching: SeedBatching = SeedBatching.JOINT
    attitude_mean_samples: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.attitude_mean_samples, int) and not isinstance(self.attitude_mean_samples, bool)
                and 1 <= self.attitude_mean_samples <= 16):
            raise ConfigError(f"train: attitude_mean_samples = {self.attitude_mean_samples!r} must be an integer "
                              f"in 1..16")
        if not 0 <= self.eps_hold_episodes <= self.eps_end_episode:
            raise ConfigError("train: need 0 <= eps_hold_episodes <= eps_end_episode")
        if not 0.0 <= self.eps_final <= 1.0 or not 0.0 <= self.later_steps_epsilon <= 1.0:
            raise ConfigError("train: eps_final and later_steps_epsilon must be in [0, 1]")
        if not 0 < self.success_needed <= self.success_window:
            raise ConfigError(f"train: success_needed = {self.success_needed} must be in 1..success_window "
                              f"({self.success_window})")
        if self.max_episodes_per_step < 1:
            raise ConfigError("train: max_episodes_per_step must be >= 1")
        if not (isinstance(self.envs_per_seed, int) and self.envs_per_seed >= 1):
            raise ConfigError(f"train: envs_per_seed = {self.envs_per_seed!r} must be an integer >= 1")

    def epsilon(self, step: int, episode: np.ndarray | int) -> np.ndarray:
        """Exploration rate of the episode with 0-based index ``episode`` of curriculum ``step``."""
        e = np.asarray(episode, dtype=float)
        if step > 0:
            return np.full(e.shape, self.later_steps_epsilon)
        span = max(self.eps_end_episode - self.eps_hold_episodes, 1)
        lin = 1.0 - (1.0 - self.eps_final) * (e - self.eps_hold_episodes) / span
        return np.where(e < self.eps_hold_episodes, 1.0, np.where(e < self.eps_end_episode, lin, self.eps_final))


EPISODE_FIELDS = ("seed", "curriculum_step", "episode_in_step", "episode", "epsilon", "return", "agent_steps",
                  "end", "success", "sim_time_s")


@dataclass
class SeedProgress:
    """Where one seed's training stands (what a checkpoint stores)."""

    seed: int
    step: int = 0
    episodes_started: int = 0  # in the current step
    episodes_done: int = 0  # in the current step
    total_episodes: int = 0
    successes: deque = field(default_factory=deque)
    episodes_per_step: list[int] = field(default_factory=list)
    sim_time_per_step_s: list[float] = field(default_factory=list)
    wall_per_step_s: list[float] = field(default_factory=list)
    sim_time_s: float = 0.0
    epsilon: float = 1.0  # of the most recently started episode
    finished: bool = False
    capped: bool = False

    def to_json(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["successes"] = list(self.successes)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SeedProgress:
        d = dict(d)
        d["successes"] = deque(d.get("successes", []))
        return cls(**d)


class Trainer:
    """Trains one agent per seed on the 1D basis task with the curriculum.

    Args:
        vehicle: a SimulatedVehicle with n = len(agents) * envs_per_seed environments whose
            agent rate is the case's f_ag.
        agents: one agent per seed (``begin_step``, ``act``, ``update``, ``unvisited_pairs``).
        discretizer: the curriculum discretizer of the case.
        on_episode: called with each finished episode's row (a dict of EPISODE_FIELDS).
        on_progress: called after every agent step with the list of SeedProgress.
    """

    def __init__(self, case: TrainingCase, config: TrainConfig, vehicle: SimulatedVehicle, agents: list[Any],
                 discretizer: Any, seeds: list[int], progress: list[SeedProgress] | None = None,
                 on_episode: Callable[[dict[str, Any]], None] | None = None,
                 on_checkpoint: Callable[[], None] | None = None,
                 on_progress: Callable[[list[SeedProgress]], None] | None = None) -> None:
        self.case, self.config, self.vehicle, self.agents, self.disc = case, config, vehicle, agents, discretizer
        self.seeds = list(seeds)
        k = len(agents)
        e = config.envs_per_seed
        if vehicle.n != k * e:
            raise ConfigError(f"the simulated vehicle has {vehicle.n} environments; {k} seeds x {e} envs need {k * e}")
        self.k, self.e, self.n = k, e, k * e
        self.group = np.repeat(np.arange(k), e)  # seed index of each env
        self.rngs = [np.random.default_rng([s, 2]) for s in self.seeds]
        # platform phases: env j of seed s draws from stream (s, 3, j), whatever the batch holds
        vehicle.env_rngs = [np.random.default_rng([self.seeds[g], 3, j]) for g in range(k) for j in range(e)]
        self.progress = progress or [SeedProgress(seed=s) for s in self.seeds]
        self.on_episode, self.on_checkpoint, self.on_progress = on_episode, on_checkpoint, on_progress
        n = self.n
        self.reward = Reward(case, n)
        self.settle = np.zeros(n, dtype=np.int64)
        self.parked = np.zeros(n, dtype=bool)  # envs of finished seeds, hovering out of the way
        self.n_step = np.zeros(n, dtype=np.int64)
        self.counter = np.zeros(n, dtype=np.int64)
        self.state = np.zeros((n, 5), dtype=np.int64)
        self.pitch_idx = np.full(n, case.n_theta, dtype=np.int64)
        self.ep_return = np.zeros(n)
        self.ep_index = np.zeros(n, dtype=np.int64)
        self.ep_eps = np.ones(n)
        self.active = np.zeros(n, dtype=bool)
        self.grid = case.pitch_grid_rad
        self.n_ep = case.steps_per_train_episode
        self._recent = np.zeros((config.attitude_mean_samples, n))  # last K pitch set-points, newest first
        # randomized conditions: a stream of their own per seed, so the paper's streams are untouched
        self.randomizer = Randomizer(config.randomize, vehicle) if config.randomize.active else None
        self.rand_rngs = [np.random.default_rng([s, 5]) for s in self.seeds]
        self.rand_values = {f"rand.{key}": np.full(n, np.nan) for key in (self.randomizer.keys if self.randomizer
                                                                           else [])}
        self._step_wall_start = [time.perf_counter()] * k
        self._step_sim_start = [p.sim_time_s for p in self.progress]
        for p in self.progress:  # a resumed step keeps its success window; its transfer is in the tables
            if not p.successes:
                p.successes = deque([0] * config.success_window, maxlen=config.success_window)
            else:
                p.successes = deque(p.successes, maxlen=config.success_window)

    # ------------------------------------------------------------------ helpers
    def latest_step(self, g: int) -> int:
        if self.config.curriculum is CurriculumMode.SIMULTANEOUS:
            return self.case.n_cs
        return self.progress[g].step

    def _norm_x(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs = self.vehicle.observation
        c = self.case
        p = np.clip(obs.position_m[:, 0] / c.p_max_m, -1.0, 1.0)
        v = np.clip(obs.velocity_m_s[:, 0] / c.v_max_m_s, -1.0, 1.0)
        a = np.clip(obs.acceleration_m_s2[:, 0] / c.a_max_m_s2, -1.0, 1.0)
        return p, v, a

    def _discretize(self, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n, 5), dtype=np.int64)
        for g in range(self.k):
            rows = self.group == g
            out[rows] = self.disc.discretize(p[rows], v[rows], a[rows], self.pitch_idx[rows], self.latest_step(g))
        return out

    def _start_episodes(self, mask: np.ndarray) -> None:
        """Reset the masked envs for a new episode of their seed's current step."""
        if not mask.any():
            return
        c, n = self.case, self.n
        x0 = np.zeros(n)
        for g in np.unique(self.group[mask]):
            rows = mask & (self.group == g)
            m = int(rows.sum())
            p = self.progress[g]
            rng = self.rngs[g]
            first_step = p.step == 0 or self.config.curriculum is CurriculumMode.SIMULTANEOUS
            if first_step:
                x0[rows] = np.clip(rng.normal(0.0, c.init_sigma_m, m), -c.x_max_m, c.x_max_m)
            else:
                x0[rows] = rng.uniform(-c.x_max_m, c.x_max_m, m)
            idx = p.episodes_started + np.arange(m)
            self.ep_index[rows] = idx
            self.ep_eps[rows] = self.config.epsilon(0 if first_step else p.step, idx)
            p.epsilon = float(self.ep_eps[rows][-1])
            p.episodes_started += m
            if self.randomizer is not None:
                for key, values in self.randomizer.apply(self.vehicle, rows, self.rand_rngs[g]).items():
                    self.rand_values[f"rand.{key}"][rows] = values
        pos = np.stack([x0, np.zeros(n), np.full(n, c.z_init_train_m)], axis=1)
        self.parked[mask] = False
        self.vehicle.reset(mask, pos, 0.0, Setpoints.hold(n, c.v_z_ref_m_s, 0.0), keep_clock=True)
        self.pitch_idx[mask] = c.n_theta
        self._recent[:, mask] = 0.0
        self.settle[mask] = self.vehicle.settle_intervals
        self.n_step[mask] = 0
        self.counter[mask] = 0
        self.ep_return[mask] = 0.0
        self.active[mask] = False

    def _begin_step(self, g: int) -> None:
        p = self.progress[g]
        transfer = self.config.curriculum is CurriculumMode.SEQUENTIAL
        if self.config.curriculum is not CurriculumMode.SIMULTANEOUS:
            self.agents[g].begin_step(p.step, transfer=transfer)
        p.episodes_started = p.episodes_done = 0
        p.successes = deque([0] * self.config.success_window, maxlen=self.config.success_window)
        self._step_wall_start[g] = time.perf_counter()
        self._step_sim_start[g] = p.sim_time_s

    def _finish_step(self, g: int, capped: bool) -> None:
        p = self.progress[g]
        p.episodes_per_step.append(p.episodes_done)
        p.sim_time_per_step_s.append(p.sim_time_s - self._step_sim_start[g])
        p.wall_per_step_s.append(time.perf_counter() - self._step_wall_start[g])
        p.capped = p.capped or capped
        last = self.case.n_cs if self.config.curriculum is not CurriculumMode.SIMULTANEOUS else 0
        if p.step >= last or self.config.curriculum is CurriculumMode.SIMULTANEOUS:
            p.finished = True
        else:
            p.step += 1
            self._begin_step(g)

    def _park(self, mask: np.ndarray) -> None:
        """Envs of finished seeds hover at the start height, level and at rest, away from
        the ground and the platform: a vehicle left to sink onto the ground would keep the
        engine solving its contacts until the last seed finishes (the costly part of a step)."""
        if not mask.any():
            return
        c, n = self.case, self.n
        pos = np.stack([np.zeros(n), np.zeros(n), np.full(n, c.z_init_train_m)], axis=1)
        self.vehicle.reset(mask, pos, 0.0, Setpoints.hold(n, 0.0, 0.0), keep_clock=True)
        self.pitch_idx[mask] = c.n_theta
        self.parked |= mask

    # ------------------------------------------------------------------ main loop
    def run(self, stop: Callable[[], bool] | None = None, restored: bool = False) -> list[SeedProgress]:
        """Train until every seed has finished its curriculum (or ``stop()`` returns True).

        ``stop`` is checked at the top of each agent step, where :meth:`on_progress` left the
        training: a state a checkpoint (:mod:`landing.snapshot`) captures whole. ``restored``:
        the state was restored from such a checkpoint, so the loop goes on from it as is."""
        c, veh = self.case, self.vehicle
        if not restored:
            for g, p in enumerate(self.progress):
                if p.step == 0 and p.episodes_started == 0 and not p.finished:
                    self._begin_step(g)
            live = np.array([not self.progress[g].finished for g in self.group])
            self._park(~live)
            self._start_episodes(live)
        setpoints = Setpoints.hold(self.n, c.v_z_ref_m_s, 0.0)
        dt_ag = c.agent_dt_s
        while not all(p.finished for p in self.progress):
            if stop is not None and stop():
                break
            # act on the current state
            ready = self.active.copy()
            actions = np.full(self.n, 2, dtype=np.int64)
            for g in range(self.k):
                rows = ready & (self.group == g)
                if rows.any():
                    actions[rows] = self.agents[g].act(self.state[rows], self.ep_eps[rows], self.rngs[g])
            delta = np.where(actions == 0, 1, np.where(actions == 1, -1, 0))
            self.pitch_idx = np.where(ready, np.clip(self.pitch_idx + delta, 0, 2 * c.n_theta), self.pitch_idx)
            setpoints.pitch_rad[:] = self.grid[self.pitch_idx]
            if len(self._recent) > 1:
                self._recent = np.roll(self._recent, 1, axis=0)
                self._recent[0] = np.where(self.parked, 0.0, setpoints.pitch_rad)
                setpoints.pitch_rad[:] = self._recent.mean(axis=0)
            setpoints.v_z_m_s[:] = np.where(self.parked, 0.0, c.v_z_ref_m_s)
            veh.advance(setpoints)
            for p in self.progress:
                if not p.finished:
                    p.sim_time_s += dt_ag * self.e  # every env of the seed flew this interval
            p_x, v_x, a_x = self._norm_x()
            new_state = self._discretize(p_x, v_x, a_x)
            h = self.grid[self.pitch_idx] / c.theta_max_rad
            # envs that finished settling observe s_0 now
            settling = self.settle > 0
            self.settle[settling] -= 1
            now_ready = settling & (self.settle == 0)
            if now_ready.any():
                veh.begin_episode(now_ready)
                self.state[now_ready] = new_state[now_ready]
                self.reward.start(now_ready, p_x, v_x, h, new_state[:, 0])
                self.active |= now_ready
            if ready.any():
                self._transition(ready, actions, new_state, p_x, v_x, h)
            if self.on_progress is not None:
                self.on_progress(self.progress)
        return self.progress

    def _transition(self, ready: np.ndarray, actions: np.ndarray, new_state: np.ndarray, p_x: np.ndarray,
                    v_x: np.ndarray, h: np.ndarray) -> None:
        c, cfg, veh = self.case, self.config, self.vehicle
        self.n_step[ready] += 1
        prev_step, step_new = self.state[:, 0], new_state[:, 0]
        same = prev_step == step_new
        self.counter = np.where(ready, np.where(same, self.counter + 1, 0), self.counter)
        latest = np.array([self.latest_step(g) for g in self.group])
        success = basis_success(c, self.counter, new_state, latest)
        end = basis_end(c, self.n_step, veh.vehicle_state().position_m, success,
                        veh.touchdown.happened | veh.touchdown.engine_contact, veh.diverged, veh.floor_drop_m())
        end = np.where(ready, end, End.NONE)
        r = self.reward(p_x, v_x, h, prev_step, step_new, end, ready)
        done = end != End.NONE
        for g in range(self.k):
            rows = ready & (self.group == g)
            if rows.any():
                self.agents[g].update(self.state[rows], actions[rows], r[rows], new_state[rows],
                                      np.ones(int(rows.sum()), dtype=bool), self.rngs[g], done=done[rows])
        self.ep_return += np.where(ready, r, 0.0)
        self.state = np.where(ready[:, None], new_state, self.state)
        ended = ready & done
        if not ended.any():
            return
        self.counter[ended] = 0
        restart = np.zeros(self.n, dtype=bool)
        park = np.zeros(self.n, dtype=bool)
        for i in np.flatnonzero(ended):
            g = self.group[i]
            p = self.progress[g]
            if p.finished:
                continue
            succ = int(end[i] == End.SUCCESS)
            row = {"seed": p.seed, "curriculum_step": p.step, "episode_in_step": int(self.ep_index[i]),
                   "episode": p.total_episodes, "epsilon": float(self.ep_eps[i]),
                   "return": float(self.ep_return[i]), "agent_steps": int(self.n_step[i]),
                   "end": End(int(end[i])).name.lower(), "success": succ,
                   "sim_time_s": float(self.n_step[i] * c.agent_dt_s),
                   **{key: float(v[i]) for key, v in self.rand_values.items()}}
            p.episodes_done += 1
            p.total_episodes += 1
            p.successes.append(succ)
            if self.on_episode is not None:
                self.on_episode(row)
            restart[i] = True
            reached = sum(p.successes) >= cfg.success_needed
            capped = p.episodes_done >= cfg.max_episodes_per_step
            if reached or capped:
                self._finish_step(g, capped=capped and not reached)
                group_rows = self.group == g
                restart |= group_rows
                if p.finished:
                    restart &= ~group_rows
                    park |= group_rows
                    self.active[group_rows] = False
                    self.settle[group_rows] = 0
                if self.on_checkpoint is not None:
                    self.on_checkpoint()
        self._start_episodes(restart)
        self._park(park)
