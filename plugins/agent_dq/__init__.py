"""Double Q-learning with the sequential curriculum (METHOD.md section 5), the paper's agent.

Two tables Q_A, Q_B and one shared visit counter n over (step, p_d, v_d, a_d, i_theta, action).
Greedy on (Q_A + Q_B) / 2 with numpy's first-index tie break; learning rate
max((n + 1)^-omega, alpha_min); a fair coin picks the table to update; the bootstrap term is
dropped iff the curriculum step of s_t+1 differs from that of s_t (A4; optionally also on done).
A batch of transitions is applied one after another in order, so N environments sharing the
tables learn exactly as the same transitions would sequentially (FINDINGS.md: summing
duplicate updates from one pre-batch value breaks learning at large N).
"""

from __future__ import annotations

import enum
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

import landing
from landing import ArtifactError, ConfigError
from landing.artifacts import atomic_write_npz, write_json

__all__ = ["DQConfig", "DoubleQAgent", "FORMAT_VERSION"]

FORMAT_VERSION = 1


@dataclass(frozen=True, kw_only=True)
class DQConfig:
    """Double Q-learning hyper-parameters (paper Table 3) and the named choices of METHOD.md.

    The curriculum schedule (epsilon, end-of-step criterion, episode cap, curriculum mode) is
    the core's ``TrainConfig``: it is bookkeeping of the training loop, shared by every agent.

    Attributes:
        gamma: discount. omega, alpha_min: learning-rate schedule max((n+1)^-omega, alpha_min).
        cut_bootstrap_on_done: also drop the bootstrap term on terminal transitions (A4; the
            authors bootstrap through them, the default).
    """

    gamma: float = 0.99
    omega: float = 0.51
    alpha_min: float = 0.02949
    cut_bootstrap_on_done: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"agent dq: gamma = {self.gamma} must be in [0, 1]")
        if not self.omega > 0:
            raise ConfigError(f"agent dq: omega = {self.omega} must be > 0")
        if not 0.0 < self.alpha_min <= 1.0:
            raise ConfigError(f"agent dq: alpha_min = {self.alpha_min} must be in (0, 1]")


@numba.njit(cache=True)
def _update_kernel(qa, qb, visits, s, a, r, s2, cut, coin, mask, gamma, omega, alpha_min):
    for j in range(s.shape[0]):
        if not mask[j]:
            continue
        i0, i1, i2, i3, i4 = s[j, 0], s[j, 1], s[j, 2], s[j, 3], s[j, 4]
        n0, n1, n2, n3, n4 = s2[j, 0], s2[j, 1], s2[j, 2], s2[j, 3], s2[j, 4]
        act = a[j]
        nv = visits[i0, i1, i2, i3, i4, act]
        alpha = (nv + 1.0) ** (-omega)
        if alpha < alpha_min:
            alpha = alpha_min
        if coin[j] == 0:
            upd, other = qa, qb
        else:
            upd, other = qb, qa
        target = r[j]
        if not cut[j]:
            best = 0
            bv = upd[n0, n1, n2, n3, n4, 0]
            for k in range(1, upd.shape[5]):
                if upd[n0, n1, n2, n3, n4, k] > bv:
                    bv = upd[n0, n1, n2, n3, n4, k]
                    best = k
            target += gamma * other[n0, n1, n2, n3, n4, best]
        q = upd[i0, i1, i2, i3, i4, act]
        upd[i0, i1, i2, i3, i4, act] = q + alpha * (target - q)
        visits[i0, i1, i2, i3, i4, act] = nv + 1.0


class DoubleQAgent:
    """Tables of one agent; every array has the full curriculum shape from the start, and
    :meth:`begin_step` fills a new step's slice (the authors append slices one at a time)."""

    def __init__(self, config: DQConfig, state_shape: tuple[int, ...], n_actions: int,
                 q_scaling: np.ndarray, meta: dict[str, Any] | None = None) -> None:
        self.config = config
        shape = tuple(state_shape) + (n_actions,)
        self.q_a = np.zeros(shape)
        self.q_b = np.zeros(shape)
        self.visits = np.zeros(shape)
        self.q_scaling = np.asarray(q_scaling, dtype=float)
        self.meta = dict(meta or {})

    @property
    def n_steps(self) -> int:
        return self.q_a.shape[0]

    def begin_step(self, step: int, transfer: bool = True) -> None:
        """Prepare the slice of a new curriculum step: a copy of the previous slice scaled by
        r_max[step] / r_max[step - 1] (``transfer``), or zeros (the no-transfer ablation)."""
        if step == 0:
            return
        if transfer:
            s = self.q_scaling[step - 1]
            self.q_a[step] = self.q_a[step - 1] * s
            self.q_b[step] = self.q_b[step - 1] * s
            self.visits[step] = self.visits[step - 1]  # not scaled: the learning rate keeps decaying (A9)
        else:
            self.q_a[step] = 0.0
            self.q_b[step] = 0.0
            self.visits[step] = 0.0

    def q_mean(self, states: np.ndarray) -> np.ndarray:
        idx = tuple(np.asarray(states).T)
        return 0.5 * (self.q_a[idx] + self.q_b[idx])

    def greedy(self, states: np.ndarray) -> np.ndarray:
        return np.argmax(self.q_mean(states), axis=1)

    def act(self, states: np.ndarray, epsilon: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
        n = len(states)
        greedy = self.greedy(states)
        explore = rng.random(n) < np.broadcast_to(epsilon, (n,))
        random_actions = rng.integers(0, self.q_a.shape[-1], n)
        return np.where(explore, random_actions, greedy)

    def update(self, states: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_states: np.ndarray,
               mask: np.ndarray, rng: np.random.Generator, done: np.ndarray | None = None) -> None:
        """Apply the masked transitions in order (row 0 first)."""
        states = np.ascontiguousarray(states, dtype=np.int64)
        next_states = np.ascontiguousarray(next_states, dtype=np.int64)
        cut = states[:, 0] != next_states[:, 0]
        if self.config.cut_bootstrap_on_done and done is not None:
            cut = cut | np.asarray(done, dtype=bool)
        coin = rng.integers(0, 2, len(states))
        c = self.config
        _update_kernel(self.q_a, self.q_b, self.visits, states, np.ascontiguousarray(actions, dtype=np.int64),
                       np.ascontiguousarray(rewards, dtype=float), next_states, cut, coin,
                       np.ascontiguousarray(mask, dtype=np.bool_), c.gamma, c.omega, c.alpha_min)

    @classmethod
    def ensemble(cls, agents: list[DoubleQAgent], rule: str = "mean") -> DoubleQAgent:
        """One agent acting for ``agents`` (the visit counts summed). The members must share
        shape and curriculum scaling.

        ``rule = "mean"``: greedy on the mean of the members' Q values (their tables averaged).
        ``rule = "vote"``: in every state, the action most members' greedy choice is; a tie goes
        to the highest mean of the members' Q values each divided by that member's largest
        magnitude in the state (so no member outvotes the others by the scale of its values).
        The tables then hold the votes plus that tie-break / 1000: a score per action, not a Q
        value, which the ensemble's greedy policy is all that is used for."""
        if not agents:
            raise ConfigError("an ensemble needs at least one agent")
        if rule not in ("mean", "vote"):
            raise ConfigError(f"ensemble rule {rule!r} is not 'mean' or 'vote'")
        first = agents[0]
        for a in agents[1:]:
            if a.q_a.shape != first.q_a.shape or not np.array_equal(a.q_scaling, first.q_scaling):
                raise ConfigError(f"ensemble members differ in table shape ({a.q_a.shape} vs {first.q_a.shape}) "
                                  f"or curriculum scaling; train them with one case and discretizer")
        meta = {**first.meta, "ensemble_members": len(agents), "ensemble_rule": rule}
        out = cls(first.config, first.q_a.shape[:-1], first.q_a.shape[-1], first.q_scaling, meta)
        if rule == "mean":
            out.q_a = np.mean([a.q_a for a in agents], axis=0)
            out.q_b = np.mean([a.q_b for a in agents], axis=0)
        else:
            n_actions = first.q_a.shape[-1]
            votes = np.zeros(first.q_a.shape)
            tie = np.zeros(first.q_a.shape)
            for a in agents:
                q = 0.5 * (a.q_a + a.q_b)
                votes += np.eye(n_actions)[np.argmax(q, axis=-1)]
                tie += q / (np.abs(q).max(axis=-1, keepdims=True) + 1e-12)
            out.q_a = votes + 1e-3 * tie / len(agents)  # |tie term| < 1e-3: never outweighs a vote
            out.q_b = out.q_a.copy()
        out.visits = np.sum([a.visits for a in agents], axis=0)
        return out

    def unvisited_pairs(self, up_to_step: int | None = None) -> int:
        v = self.visits if up_to_step is None else self.visits[: up_to_step + 1]
        return int((v == 0).sum())

    # ------------------------------------------------------------------ artifacts
    def state_dict(self) -> dict[str, Any]:
        return {"q_a": self.q_a, "q_b": self.q_b, "visits": self.visits}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write ``path`` (.npz tables) and ``path`` with .json (metadata), atomically."""
        path = Path(path)
        meta = {"format_version": FORMAT_VERSION, "agent": "dq", "shape": list(self.q_a.shape),
                "config": _jsonable(asdict(self.config)), **self.meta}
        atomic_write_npz(path, q_a=self.q_a, q_b=self.q_b, visits=self.visits, q_scaling=self.q_scaling)
        write_json(path.with_suffix(".json"), meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str], expect: dict[str, Any] | None = None) -> DoubleQAgent:
        """Load tables saved by :meth:`save`; ``expect`` metadata must match (case, shape)."""
        path = Path(path)
        jpath = path.with_suffix(".json")
        if not path.exists() or not jpath.exists():
            raise ArtifactError(f"agent tables {path} (and {jpath.name}) not found; train with 'landing train' first")
        try:
            meta = json.loads(jpath.read_text())
        except (OSError, ValueError) as exc:
            raise ArtifactError(f"{jpath} is not valid JSON ({exc}); the run folder is damaged, retrain") from exc
        if not isinstance(meta, dict):
            raise ArtifactError(f"{jpath} is damaged (not a JSON object); retrain")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ArtifactError(f"{jpath}: format version {meta.get('format_version')!r}, this landing reads "
                                f"version {FORMAT_VERSION}; retrain or use the landing release that wrote it")
        for key, value in (expect or {}).items():
            if meta.get(key) != value:
                raise ArtifactError(f"{jpath}: {key} is {meta.get(key)!r} but {value!r} was expected; "
                                    f"evaluate it with the case and discretization it was trained for")
        try:
            with np.load(path) as data:
                q_a, q_b, visits, q_scaling = data["q_a"], data["q_b"], data["visits"], data["q_scaling"]
        except Exception as exc:  # truncated or foreign files surface as many numpy/zip errors
            raise ArtifactError(f"{path} is truncated or not a landing table file ({exc}); retrain") from exc
        if list(q_a.shape) != meta.get("shape") or q_b.shape != q_a.shape or visits.shape != q_a.shape:
            raise ArtifactError(f"{path}: table shapes do not match the metadata; the file is damaged, retrain")
        for name, arr, kinds in (("q_a", q_a, "f"), ("q_b", q_b, "f"), ("visits", visits, "fiu"),
                                 ("q_scaling", q_scaling, "f")):
            if arr.dtype.kind not in kinds:
                raise ArtifactError(f"{path}: {name} has dtype {arr.dtype}, expected "
                                    f"{'a float' if kinds == 'f' else 'a number'} type; the file is damaged, retrain")
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                raise ArtifactError(f"{path}: {name} holds NaN or infinite values; the file is damaged, retrain")
        config = _config_from_json(meta.get("config", {}))
        agent = cls(config, q_a.shape[:-1], q_a.shape[-1], q_scaling, {k: v for k, v in meta.items()
                                                                        if k not in ("format_version", "agent",
                                                                                     "shape", "config")})
        agent.q_a, agent.q_b, agent.visits = q_a.copy(), q_b.copy(), visits.copy()
        return agent


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (v.value if isinstance(v, enum.Enum) else v) for k, v in d.items()}


def _config_from_json(d: dict[str, Any]) -> DQConfig:
    try:
        return DQConfig(**d)
    except TypeError as exc:
        raise ArtifactError(f"agent config in the metadata is not understood ({exc}); retrain") from exc


def make_dq(config: DQConfig, *, case: landing.TrainingCase, discretizer: Any, **_: object) -> DoubleQAgent:
    return DoubleQAgent(config, discretizer.state_shape, case.n_actions, case.q_scaling,
                        meta={"case": case.name})


make_dq.load = DoubleQAgent.load  # type: ignore[attr-defined]
make_dq.ensemble = DoubleQAgent.ensemble  # type: ignore[attr-defined]


@landing.hookimpl
def landing_register_agents(register):  # type: ignore[no-untyped-def]
    register("dq", DQConfig, make_dq, summary="Double Q-learning with the sequential curriculum (the paper's)")
