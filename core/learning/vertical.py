"""The learned vertical axis: a third 1-D Double Q agent that times the touchdown on a heaving deck.

The paper's future work names a vertical agent; issue 22 asks it to do what pilots do on a
ship: wait over the deck and go down in a quiescent period of its heave. The agent observes
the vertical axis only (docs/METHOD_VERTICAL.md section 10 derives every number):

* state (curriculum step, height class, heave class, heave trend, time class): the height over
  the touchdown height; the deck's own vertical speed (``RelativeState.deck_heave_m_s``, what a
  ship's motion reference unit reports) low-passed and projected 0.5 s ahead, in classes of its
  training deck's spread sigma_w, or the calm class where its running RMS is under sigma_w / 4;
  the sign of its rate; the time left in the trial;
* actions, held 0.2 s: the closing speed relative to the deck, one of ``closing_m_s`` (the
  paper's 0.1 m/s first: an unvisited state, such as a calm deck's, flies it; 0 holds over the
  deck); the deadline overrides the tables (:meth:`VerticalSpec.must_go`);
* reward: 0 per step, at the contact 1 - 0.25 min(|w| / sigma_w, 2) - 0.25 min(v / v_ref, 2)
  (w the deck's heave, v the closing speed at the contact, v_ref the paper's 0.1 m/s), -1 for a
  timeout or a divergence; the discount (the Double Q agent's gamma per second) prices waiting;
* curriculum: sequential, the start height over the deck drawn up to band / 4, band / 2, then
  the whole band (the deck approach's height, where the agent takes over), the tables of a
  step copied into the next; a step ends when ``success_needed`` of the last 100 contacts were
  quiescent (|w| <= sigma_w / 2) and soft (v <= 1.5 v_ref), or at ``max_episodes_per_step``.

It flies in the 2D landing below the band (:class:`VerticalPilot`, used by
:class:`landing.learning.controller.AgentController`), the horizontal agent unchanged; it is
trained on the run's own platform, which must heave.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ArtifactError, ConfigError
from ..types import RelativeState, Setpoints
from .descent import SetpointLaw

__all__ = ["VerticalSpec", "VerticalPilot", "heave_spread_m_s", "train_vertical", "VERTICAL_TABLES",
           "load_vertical"]

VERTICAL_TABLES = "vertical"  # the run folder's vertical.npz / vertical.json


@dataclass(frozen=True, kw_only=True)
class VerticalSpec:
    """The vertical agent's task, derived from the case, the law and the training deck.

    Attributes:
        band_m: it acts below this height over the touchdown height (the deck approach's).
        heave_scale_m_s: sigma_w, the standard deviation of the training deck's heave speed.
        closing_m_s: the action grid, closing speeds relative to the deck.
        height_edges_m: the height classes' edges (twice the paper's 0.1 m position noise and
            up: 0.2, 0.4, 0.7 m).
        heave_edges: the heave classes' edges in units of sigma_w.
        time_edges_s: the time-left classes' edges.
        deadline_s: the trial time by which it must have landed (t_max_eval less 0.5 s).
        start_time_s: the trial time at which it takes over (the deck approach's arrival).
        fast_filter_s, slow_filter_s: the heave low-pass time constants (the trend: fast - slow).
        n_steps: curriculum steps (start heights band / 4, band / 2, band).
        success_needed, success_window: a step's end criterion.
        max_episodes_per_step: the cap of a step.
        v_ref_m_s: the paper's descent, the soft contact's scale.
        eps_hold_episodes, eps_end_episode, eps_final, later_steps_epsilon: the exploration
            schedule (the curriculum's, scaled to the step's cap).
        heave_weight, closing_weight: the contact reward's weights per sigma_w and per v_ref.
        lookahead_s: how far ahead the heave class projects the filtered heave.
        decision_s: how long a decision is held.
        calm_filter_s, calm_fraction: the running RMS of the heave and the share of sigma_w
            under which the deck is calm (its own class).
        go_margin_s: the deadline's margin (:meth:`must_go`).
    """

    band_m: float
    heave_scale_m_s: float
    closing_m_s: tuple[float, ...] = (0.1, 0.0, 0.05, 0.2)
    height_edges_m: tuple[float, ...] = (0.05, 0.1, 0.2, 0.4, 0.7)
    heave_edges: tuple[float, ...] = (-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0)
    time_edges_s: tuple[float, ...] = (2.0, 5.0)
    deadline_s: float = 22.0
    start_time_s: float = 11.5
    fast_filter_s: float = 0.2
    slow_filter_s: float = 0.6
    n_steps: int = 3
    success_needed: int = 80
    success_window: int = 100
    max_episodes_per_step: int = 1500
    v_ref_m_s: float = 0.1
    eps_hold_episodes: int = 200
    eps_end_episode: int = 800
    eps_final: float = 0.01
    later_steps_epsilon: float = 0.05
    heave_weight: float = 0.25
    closing_weight: float = 0.25
    lookahead_s: float = 0.5
    decision_s: float = 0.2
    calm_filter_s: float = 4.0
    go_margin_s: float = 0.5
    calm_fraction: float = 0.25

    def __post_init__(self) -> None:
        if not (math.isfinite(self.band_m) and self.band_m > 0):
            raise ConfigError("train.method_options: vertical_agent acts below the deck approach's height; set "
                              "deck_approach_height_m > 0 (1.0 m is the documented value)")
        if not (math.isfinite(self.heave_scale_m_s) and self.heave_scale_m_s >= 0.02):
            raise ConfigError(f"train.method_options: vertical_agent learns to time the touchdown to the deck's "
                              f"heave, and the training platform does not heave (heave speed sigma "
                              f"{self.heave_scale_m_s:.3f} m/s); train on a heaving deck (--platform "
                              f"ship:sea_state=4) or set vertical_agent = false")
        if not self.deadline_s > self.start_time_s:
            raise ConfigError(f"vertical agent: the deadline ({self.deadline_s:g} s) must come after the take-over "
                              f"({self.start_time_s:g} s); lengthen t_max_eval_s")

    @classmethod
    def derived(cls, case: Any, law: SetpointLaw, heave_scale_m_s: float) -> VerticalSpec:
        return cls(band_m=law.approach_height_m, heave_scale_m_s=float(heave_scale_m_s),
                   deadline_s=float(case.t_max_eval_s) - 0.5, start_time_s=float(law.approach_until_s),
                   v_ref_m_s=abs(float(case.v_z_ref_m_s)))

    @property
    def state_shape(self) -> tuple[int, ...]:
        return (self.n_steps, len(self.height_edges_m) + 1, len(self.heave_edges) + 2, 2, len(self.time_edges_s) + 1)

    @property
    def n_actions(self) -> int:
        return len(self.closing_m_s)

    def decision_steps(self, rate_hz: float) -> int:
        """Agent steps one decision is held for (``decision_s`` at the agent's rate)."""
        return max(1, int(round(self.decision_s * rate_hz)))

    def epsilon(self, step: int, episode: np.ndarray) -> np.ndarray:
        """The curriculum's schedule, scaled to the step's cap: 1 for ``eps_hold_episodes``, then
        linear to ``eps_final`` at ``eps_end_episode``; later steps ``later_steps_epsilon``."""
        e = np.asarray(episode, dtype=float)
        if step > 0:
            return np.full(e.shape, self.later_steps_epsilon)
        lin = 1.0 - (1.0 - self.eps_final) * (e - self.eps_hold_episodes) / (self.eps_end_episode - self.eps_hold_episodes)
        return np.clip(np.where(e < self.eps_hold_episodes, 1.0, lin), self.eps_final, 1.0)

    def start_height_max_m(self, step: int) -> float:
        return self.band_m * (2.0 ** (step - (self.n_steps - 1)))

    def states(self, step: int, height_m: np.ndarray, heave_m_s: np.ndarray, trend: np.ndarray,
               time_s: np.ndarray, rms_m_s: np.ndarray | None = None) -> np.ndarray:
        """(N, 5) discretized states (step, height, heave, trend, time left); the heave class is
        the last one, calm, where the heave's running RMS ``rms_m_s`` is below ``calm_fraction``
        sigma_w (a deck that does not heave: nothing to time)."""
        n = len(height_m)
        out = np.empty((n, 5), dtype=np.int64)
        out[:, 0] = step
        out[:, 1] = np.digitize(height_m, self.height_edges_m)
        out[:, 2] = np.digitize(np.asarray(heave_m_s) / self.heave_scale_m_s, self.heave_edges)
        if rms_m_s is not None:
            out[np.asarray(rms_m_s) < self.calm_fraction * self.heave_scale_m_s, 2] = len(self.heave_edges) + 1
        out[:, 3] = np.asarray(trend) > 0
        out[:, 4] = np.digitize(self.deadline_s - np.asarray(time_s), self.time_edges_s)
        return out

    def must_go(self, height_m: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        """Where the time left no longer allows waiting: the descent at the largest closing speed
        plus ``go_margin_s`` (the trial's deadline is kept whatever the tables say, as the gate keeps it)."""
        return self.deadline_s - np.asarray(time_s) <= np.maximum(height_m, 0.0) / max(self.closing_m_s) + self.go_margin_s

    def reward(self, closing_m_s: np.ndarray, heave_m_s: np.ndarray) -> np.ndarray:
        """The contact's reward: 1 less half the heave (in sigma_w) less half the closing speed (in v_ref)."""
        w = np.minimum(np.abs(heave_m_s) / self.heave_scale_m_s, 2.0)
        v = np.minimum(np.maximum(closing_m_s, 0.0) / self.v_ref_m_s, 2.0)
        return 1.0 - self.heave_weight * w - self.closing_weight * v

    def quiescent_soft(self, closing_m_s: np.ndarray, heave_m_s: np.ndarray) -> np.ndarray:
        return (np.abs(heave_m_s) <= 0.5 * self.heave_scale_m_s) & (closing_m_s <= 1.5 * self.v_ref_m_s)

    def to_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> VerticalSpec:
        names = {f.name for f in dataclasses.fields(cls)}
        try:
            return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names})
        except (TypeError, ValueError) as exc:
            raise ArtifactError(f"the vertical agent's spec is not understood ({exc}); retrain the run") from exc


def heave_spread_m_s(motion: Any, n: int, horizon_s: float = 300.0, seed: int = 0) -> float:
    """sigma_w: the standard deviation of the vertical speed of ``motion`` (built for ``n``
    environments, each at a phase drawn here) over ``horizon_s``, sampled every 0.5 s."""
    if hasattr(motion, "reset"):
        rng = np.random.default_rng([seed, 23])
        for i in range(n):
            one = np.zeros(n, dtype=bool)
            one[i] = True
            motion.reset(one, rng)
    samples = [np.asarray(motion.state(np.full(n, t)).velocity_m_s, dtype=float)[:, 2]
               for t in np.arange(0.0, horizon_s, 0.5)]
    return float(np.std(np.concatenate(samples)))


class VerticalPilot:
    """The vertical agent in flight for ``n`` environments: its filters and its greedy choice."""

    def __init__(self, agent: Any, spec: VerticalSpec, n: int, rate_hz: float) -> None:
        self.agent, self.spec, self.n = agent, spec, n
        self.dt = 1.0 / rate_hz
        self.fast = np.zeros(n)
        self.slow = np.zeros(n)
        self.mean_square = np.zeros(n)  # of the fast-filtered heave, over calm_filter_s
        self.fresh = np.ones(n, dtype=bool)
        self.hold = spec.decision_steps(rate_hz)
        self.left = np.zeros(n, dtype=np.int64)  # agent steps until the next decision
        self.choice = np.zeros(n, dtype=np.int64)

    def reset(self, mask: np.ndarray) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.fresh[mask] = True
        self.left[mask] = 0

    def observe(self, rel: RelativeState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Filter the deck's observed heave; (the heave expected ``lookahead_s`` from now, its
        trend, its running RMS) per environment. The trend is the lead-lag fast - slow = dw/dt (tau_s - tau_f); the
        expectation adds it over the fast filter's lag and the look-ahead."""
        w = np.zeros(self.n) if rel.deck_heave_m_s is None else np.asarray(rel.deck_heave_m_s, dtype=float)
        s = self.spec
        af, as_ = 1.0 - math.exp(-self.dt / s.fast_filter_s), 1.0 - math.exp(-self.dt / s.slow_filter_s)
        self.fast = np.where(self.fresh, w, self.fast + af * (w - self.fast))
        self.slow = np.where(self.fresh, w, self.slow + as_ * (w - self.slow))
        ac = 1.0 - math.exp(-self.dt / s.calm_filter_s)
        # from the training deck's spread (a prior the running mean forgets in calm_filter_s)
        self.mean_square = np.where(self.fresh, s.heave_scale_m_s ** 2,
                                    self.mean_square + ac * (self.fast ** 2 - self.mean_square))
        self.fresh[:] = False
        rate = (self.fast - self.slow) / (s.slow_filter_s - s.fast_filter_s)
        return self.fast + rate * (s.fast_filter_s + s.lookahead_s), rate, np.sqrt(self.mean_square)

    def states(self, rel: RelativeState, height_m: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        heave, trend, rms = self.observe(rel)
        return self.spec.states(self.spec.n_steps - 1, height_m, heave, trend, time_s, rms)

    def closing(self, rel: RelativeState, height_m: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        """The chosen closing speed below the band, NaN above it (the law's own descent there)."""
        states = self.states(rel, height_m, time_s)
        grid = np.asarray(self.spec.closing_m_s)
        decide = self.left <= 0
        if decide.any():
            self.choice[decide] = self.agent.greedy(states[decide])
            self.left[decide] = self.hold
        self.left -= 1
        chosen = np.where(self.spec.must_go(height_m, time_s), grid.max(), grid[self.choice])
        return np.where(np.asarray(height_m) < self.spec.band_m, chosen, np.nan)


def _states(spec: VerticalSpec, step: int, height_m: np.ndarray, observed: tuple[np.ndarray, ...],
            time_s: np.ndarray) -> np.ndarray:
    heave, trend, rms = observed
    return spec.states(step, height_m, heave, trend, time_s, rms)


class _Episodes:
    """Bookkeeping of one curriculum step."""

    def __init__(self, window: int) -> None:
        self.done = 0
        self.started = 0
        self.window: deque[int] = deque([0] * window, maxlen=window)


def train_vertical(make_vehicle: Callable[[int], Any], case: Any, law: SetpointLaw, agent: Any, spec: VerticalSpec,
                   seed: int, n_envs: int = 32,
                   on_episode: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Train ``agent`` (a Double Q agent with ``spec.state_shape`` tables) on the run's deck.

    Each environment starts over the deck (at its drawn phase) at a height up to the step's
    bound, the vehicle held over the deck's centre by the capture law (the PI's proportional
    cascade), and the agent's closing speed flown through ``law.vertical``. Returns the record."""
    veh = make_vehicle(n_envs)
    n = veh.n
    rng = np.random.default_rng([seed, 21])
    veh.env_rngs = [np.random.default_rng([seed, 22, j]) for j in range(n)]
    hold = dataclasses.replace(law, capture_height_m=10.0)  # the lateral hold: the capture everywhere
    pilot = VerticalPilot(agent, spec, n, case.f_ag_hz)
    grid = np.asarray(spec.closing_m_s)
    step = 0
    book = _Episodes(spec.success_window)
    record: dict[str, Any] = {"episodes_per_step": [], "quiescent_soft_per_step": [], "wall_per_step_s": [],
                              "capped": False, "heave_scale_m_s": spec.heave_scale_m_s}
    t_step = time.perf_counter()
    action = np.zeros(n, dtype=np.int64)
    hold_steps = spec.decision_steps(case.f_ag_hz)
    left = np.zeros(n, dtype=np.int64)  # agent steps until each environment's next decision
    s_dec = np.zeros((n, 5), dtype=np.int64)  # the state and action of its last decision
    a_dec = np.zeros(n, dtype=np.int64)
    has_dec = np.zeros(n, dtype=bool)
    eps = np.ones(n)
    settle = np.zeros(n, dtype=np.int64)
    ep_time = np.zeros(n)
    v_z = np.zeros(n)
    active = np.zeros(n, dtype=bool)

    def start(mask: np.ndarray) -> None:
        m = int(mask.sum())
        if not m:
            return
        h0 = rng.uniform(0.1, max(0.1, spec.start_height_max_m(step)), m)
        pos = np.zeros((n, 3))
        pos[mask, 2] = law.touchdown_height_m + h0
        veh.reset(mask, pos, 0.0, Setpoints.hold(n, 0.0, 0.0), keep_clock=True, above_platform=True)
        pilot.reset(mask)
        eps[mask] = spec.epsilon(step, book.started + np.arange(m))
        book.started += m
        settle[mask] = veh.settle_intervals
        ep_time[mask] = spec.start_time_s
        v_z[mask] = 0.0
        active[mask] = False
        left[mask] = 0
        has_dec[mask] = False

    start(np.ones(n, dtype=bool))
    rel = veh.observation
    s = _states(spec, step, law.height_m(rel.position_m[:, 2]), pilot.observe(rel), ep_time)
    while True:
        ready = active.copy()
        rel = veh.observation
        height = law.height_m(rel.position_m[:, 2])
        decide = ready & (left <= 0)
        go = ready & spec.must_go(height, ep_time)  # the deadline's, as in flight
        if decide.any():
            prev = decide & has_dec  # the last decision's transition: no reward yet, the state it led to
            if prev.any():
                agent.update(s_dec[prev], a_dec[prev], np.zeros(int(prev.sum())), s[prev],
                             np.ones(int(prev.sum()), dtype=bool), rng, done=np.zeros(int(prev.sum()), dtype=bool))
            action[decide] = agent.act(s[decide], eps[decide], rng)
            action[decide & go] = int(np.argmax(grid))
            s_dec[decide], a_dec[decide] = s[decide], action[decide]
            has_dec |= decide
            left[decide] = hold_steps
        action[go] = int(np.argmax(grid))
        left[ready] -= 1
        closing = np.where(ready, grid[action], 0.0)
        pitch, roll = hold.capture(np.zeros(n), np.zeros(n), rel.position_m, rel.velocity_m_s, np.zeros(n))
        v_z = law.vertical(v_z, rel.position_m, rel.velocity_m_s, ep_time, height, None, closing_m_s=closing)
        veh.advance(Setpoints(roll, pitch, v_z, np.zeros(n)))
        ep_time += case.agent_dt_s
        settling = settle > 0
        settle[settling] -= 1
        now_ready = settling & (settle == 0)
        if now_ready.any():
            veh.begin_episode(now_ready)
            active |= now_ready
        rel = veh.observation
        height = law.height_m(rel.position_m[:, 2])
        s2 = _states(spec, step, height, pilot.observe(rel), ep_time)
        if not ready.any():
            s = s2
            continue
        td = veh.touchdown
        touched = ready & (td.happened | td.engine_contact)
        # the closing speed at the contact (deck minus vehicle along its normal; the true state's
        # where the engine touched before the geometric test) and the deck's heave then
        v_rel = np.where(td.happened, td.relative_velocity_m_s[:, 2], veh.clean_rel[1][:, 2])
        heave = np.asarray(veh.platform_state().velocity_m_s, dtype=float)[:, 2]
        lost = ready & ~touched & (veh.diverged | (ep_time >= spec.deadline_s) | (height > spec.band_m + 1.0))
        r = np.where(touched, spec.reward(v_rel, heave), np.where(lost, -1.0, 0.0))
        done = touched | lost
        fin = done & has_dec
        if fin.any():  # the last decision's transition ends the episode with the contact's reward
            agent.update(s_dec[fin], a_dec[fin], r[fin], s2[fin], np.ones(int(fin.sum()), dtype=bool), rng,
                         done=np.ones(int(fin.sum()), dtype=bool))
        s = s2
        ended = np.flatnonzero(done)
        finished_step = False
        for i in ended:
            ok = bool(touched[i] and spec.quiescent_soft(v_rel[i:i + 1], heave[i:i + 1])[0])
            book.window.append(int(ok))
            book.done += 1
            if on_episode is not None:
                on_episode({"curriculum_step": step, "episode_in_step": book.done - 1, "touched": bool(touched[i]),
                            "closing_m_s": float(v_rel[i]) if touched[i] else float("nan"),
                            "heave_m_s": float(heave[i]) if touched[i] else float("nan"),
                            "reward": float(r[i]), "quiescent_soft": ok})
            if sum(book.window) >= spec.success_needed or book.done >= spec.max_episodes_per_step:
                record["capped"] |= sum(book.window) < spec.success_needed
                finished_step = True
                break
        if finished_step:
            record["episodes_per_step"].append(book.done)
            record["quiescent_soft_per_step"].append(sum(book.window) / spec.success_window)
            record["wall_per_step_s"].append(time.perf_counter() - t_step)
            t_step = time.perf_counter()
            if step == spec.n_steps - 1:
                break
            step += 1
            agent.begin_step(step, transfer=True)
            book = _Episodes(spec.success_window)
            start(np.ones(n, dtype=bool))
            continue
        restart = np.zeros(n, dtype=bool)
        restart[ended] = True
        start(restart)
    return record


def load_vertical(factory: Any, run_dir: str | Path) -> tuple[Any, VerticalSpec] | None:
    """A run's vertical agent and its spec (None where the run has none)."""
    path = Path(run_dir) / f"{VERTICAL_TABLES}.npz"
    if not path.exists():
        return None
    agent = factory.load(path)
    spec = agent.meta.get("vertical_spec")
    if not isinstance(spec, dict):
        raise ArtifactError(f"{path.with_suffix('.json')} holds no vertical_spec; the run folder is damaged, retrain")
    return agent, VerticalSpec.from_json(spec)
