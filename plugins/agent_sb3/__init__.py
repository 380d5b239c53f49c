"""Deep RL agents from Stable-Baselines3 (PPO, SAC, TD3, DDPG) on the 2D landing task
(``landing/Landing-v0``), trained by ``landing run --agent sb3`` and flown through the same
validation / evaluation / touchdown protocol as the tables (docs/DEEP_RL.md).

The agent trains itself (``make_sb3.trains_itself``): the run's core hands it natively batched
environments of the run's case, simulator, platform and bodies (:mod:`.vecenv`, an SB3 VecEnv
over one simulator batch) and a budget in environment steps. It acts through
``continuous_actions`` (observations / :func:`landing.learning.gym_envs.observation_scale` ->
deterministic policy -> roll, pitch in [-1, 1] x theta_max), which the core flies as a
:class:`landing.learning.controller.PolicyController`.

Saved as ``seed_<s>.npz`` (the policy's tensors as plain arrays: read with
``numpy.load(allow_pickle=False)``, no pickle) and ``seed_<s>.json`` (algorithm, config, case,
the network's shapes). Loading builds the same SB3 policy and copies the arrays in, so a run
folder from elsewhere executes no code of its own. (SB3's own ``.zip`` holds pickled objects;
it is not written.)

A training in progress writes a checkpoint every ``checkpoint_every_env_steps`` (``training_<s>.pt``
in the run folder): the policy and optimizer states, SAC's entropy coefficient, the replay
buffer's filled rows, the step and update counters and the learning curve so far, as tensors
and plain values only, read back with ``torch.load(weights_only=True)`` (PyTorch's restricted
loader: no code executes). ``landing run --resume`` continues from it: the training goes on from
the checkpoint's step count to the budget; the environments start new episodes (the interrupted
ones are not continued) and the random streams are drawn again, so the result is a training of
the same budget, not the uninterrupted run's digits.

``[agent.sb3]`` settings: :class:`SB3Config`. Needs ``pip install 'landing[sb3]'``.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

import landing
from landing import ArtifactError, ConfigError
from landing.artifacts import atomic_open, atomic_write_npz, write_json

__all__ = ["SB3Config", "SB3Agent", "ALGORITHMS", "FORMAT_VERSION"]

FORMAT_VERSION = 1
ALGORITHMS = ("ppo", "sac", "td3", "ddpg")
INSTALL = "pip install 'landing[sb3]'"


@dataclass(frozen=True, kw_only=True)
class SB3Config:
    """A Stable-Baselines3 algorithm and its hyper-parameters (SB3's names; 0 = SB3's default).

    Attributes:
        algorithm: ``ppo``, ``sac``, ``td3`` or ``ddpg``.
        total_env_steps: training budget in environment (agent) steps, all environments counted.
        n_envs: environments stepped together in one simulator batch.
        reward: ``dense`` (potential-based shaping on top of the paper's +-1) or ``paper``.
        learning_rate, gamma: the optimiser's step size and the discount.
        batch_size: minibatch size (0: SB3's default, 64 PPO / 256 SAC, TD3, DDPG).
        n_steps: PPO's rollout length per environment. n_epochs: PPO's epochs per rollout.
        buffer_size, learning_starts: replay buffer (SAC, TD3, DDPG) and the steps before
            the first update. train_freq, gradient_steps: steps between updates and updates
            each time (off-policy; train_freq counts VecEnv steps, each n_envs env steps).
        action_noise_std: Gaussian exploration noise of TD3 / DDPG, fraction of the action range.
        hidden_units, hidden_layers: the MLP of policy and value networks.
        torch_threads: PyTorch's CPU threads (1: the machine is shared).
        checkpoint_every_env_steps: environment steps between two mid-training checkpoints
            (the resume point of ``landing run --resume``).
    """

    algorithm: str = "ppo"
    total_env_steps: int = 200_000
    n_envs: int = 16
    reward: str = "dense"
    learning_rate: float = 3e-4
    gamma: float = 0.99
    batch_size: int = 0
    n_steps: int = 256
    n_epochs: int = 10
    buffer_size: int = 200_000
    learning_starts: int = 2_000
    train_freq: int = 1
    gradient_steps: int = 0
    action_noise_std: float = 0.1
    hidden_units: int = 64
    hidden_layers: int = 2
    torch_threads: int = 1
    checkpoint_every_env_steps: int = 20_000

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(f"agent sb3: algorithm {self.algorithm!r} is not one of {', '.join(ALGORITHMS)}")
        if self.reward not in ("dense", "paper"):
            raise ConfigError(f"agent sb3: reward {self.reward!r} is not 'dense' or 'paper'")
        for name in ("total_env_steps", "n_envs", "n_steps", "n_epochs", "hidden_units", "hidden_layers",
                     "torch_threads", "train_freq", "buffer_size", "checkpoint_every_env_steps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"agent sb3: {name} = {getattr(self, name)} must be >= 1")
        if not 0 < self.learning_rate < 1 or not 0 <= self.gamma <= 1:
            raise ConfigError("agent sb3: learning_rate must be in (0, 1) and gamma in [0, 1]")


def _sb3() -> Any:
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError:
        raise landing.MissingDependencyError(f"agent 'sb3' needs Stable-Baselines3 and PyTorch: {INSTALL}") from None
    return stable_baselines3


class _Spaces:
    """An environment of the Landing spaces only (SB3 builds a policy from one; never stepped)."""

    def __init__(self) -> None:
        import gymnasium as gym

        from landing.learning.gym_envs import _box

        class Stub(gym.Env):
            def __init__(self) -> None:
                self.observation_space, self.action_space = _box()

            def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
                return np.zeros(10, np.float32), {}

            def step(self, action: Any) -> Any:
                return np.zeros(10, np.float32), 0.0, True, False, {}

        self.env = Stub()


def _model(config: SB3Config, env: Any, seed: int, for_loading: bool = False) -> Any:
    sb3 = _sb3()
    import torch

    torch.set_num_threads(config.torch_threads)
    arch = [config.hidden_units] * config.hidden_layers
    common: dict[str, Any] = {"learning_rate": config.learning_rate, "gamma": config.gamma, "seed": seed,
                              "device": "cpu", "verbose": 0}
    if config.batch_size:
        common["batch_size"] = config.batch_size
    if config.algorithm == "ppo":
        return sb3.PPO("MlpPolicy", env, n_steps=config.n_steps, n_epochs=config.n_epochs,
                       policy_kwargs={"net_arch": {"pi": arch, "vf": arch}}, **common)
    off: dict[str, Any] = {"buffer_size": 1 if for_loading else config.buffer_size,
                           "learning_starts": config.learning_starts, "train_freq": config.train_freq,
                           "gradient_steps": config.gradient_steps or -1,
                           "policy_kwargs": {"net_arch": arch}}
    if config.algorithm == "sac":
        return sb3.SAC("MlpPolicy", env, **off, **common)
    from stable_baselines3.common.noise import NormalActionNoise

    noise = NormalActionNoise(np.zeros(2), np.full(2, config.action_noise_std))
    cls = sb3.TD3 if config.algorithm == "td3" else sb3.DDPG
    return cls("MlpPolicy", env, action_noise=noise, **off, **common)


_REPLAY = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
CHECKPOINT_VERSION = 1


def _write_training(model: Any, path: Path, rows: list[tuple[Any, ...]], wall_s: float) -> None:
    """The training state of ``model`` (see the module docstring) to ``path``, atomically."""
    import torch

    state: dict[str, Any] = {"version": CHECKPOINT_VERSION, "params": model.get_parameters(),
                             "num_timesteps": int(model.num_timesteps), "n_updates": int(getattr(model, "_n_updates", 0)),
                             "episode_num": int(model._episode_num), "wall_s": float(wall_s),
                             "rows": [list(r) for r in rows]}
    if isinstance(getattr(model, "log_ent_coef", None), torch.Tensor):
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    rb = getattr(model, "replay_buffer", None)
    if rb is not None:
        n = rb.buffer_size if rb.full else rb.pos
        state["replay"] = {k: torch.from_numpy(np.array(getattr(rb, k)[:n])) for k in _REPLAY
                           if getattr(rb, k, None) is not None}
        state["replay_pos"], state["replay_full"] = int(rb.pos), bool(rb.full)
    with atomic_open(path, "wb") as fh:
        torch.save(state, fh)


def _restore_training(model: Any, path: Path) -> tuple[list[tuple[Any, ...]], float]:
    """Load a checkpoint of :func:`_write_training` into a freshly built ``model`` of the same
    config; returns the learning curve's rows and the wall time spent before it."""
    import torch

    try:
        state = torch.load(path, weights_only=True)
        if not isinstance(state, dict) or state.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"version {state.get('version') if isinstance(state, dict) else None!r}, "
                             f"expected {CHECKPOINT_VERSION}")
        model.set_parameters(state["params"], exact_match=True)
        model.num_timesteps = int(state["num_timesteps"])
        model._n_updates = int(state["n_updates"])
        model._episode_num = int(state["episode_num"])
        if "log_ent_coef" in state:
            with torch.no_grad():
                model.log_ent_coef.copy_(state["log_ent_coef"])
        rb = getattr(model, "replay_buffer", None)
        if rb is not None:
            for k, v in state["replay"].items():
                getattr(rb, k)[:len(v)] = v.numpy()
            rb.pos, rb.full = int(state["replay_pos"]), bool(state["replay_full"])
        rows = [tuple(r) for r in state["rows"]]
        wall = float(state["wall_s"])
    except Exception as exc:  # noqa: BLE001  (a truncated file or another config's: torch, zip, key errors)
        raise ArtifactError(f"{path}: the training checkpoint cannot be resumed ({type(exc).__name__}: "
                            f"{str(exc)[:200]}); delete it to train this seed again from the beginning") from None
    return rows, wall


class SB3Agent:
    """One seed's SB3 policy (see the module docstring)."""

    def __init__(self, config: SB3Config, case: Any, seed: int = 0, meta: dict[str, Any] | None = None) -> None:
        self.config, self.case, self.seed = config, case, seed
        self.meta = dict(meta or {})
        self.model: Any = None
        from landing.learning.gym_envs import observation_scale

        self._scale = observation_scale(case)

    # ------------------------------------------------------------------ training
    def learn(self, make_env: Callable[..., Any], *, seed: int, curve_path: Path | None = None,
              on_progress: Callable[[int, int, list[int]], None] | None = None,
              checkpoint_path: Path | None = None, resume: bool = False) -> dict[str, Any]:
        """Train for ``config.total_env_steps`` on ``make_env(n, seed, reward)`` (a batched core);
        writes the learning curve (one row per finished training episode) to ``curve_path``;
        ``on_progress(env_steps, episodes, successes of the last 100 episodes)`` now and then.
        ``checkpoint_path``: where the mid-training checkpoint is written (see the module
        docstring); with ``resume`` the training goes on from the one found there."""
        from stable_baselines3.common.callbacks import BaseCallback

        from .vecenv import LandingSB3VecEnv

        c = self.config
        venv = LandingSB3VecEnv(c.n_envs, core=make_env(c.n_envs, seed, c.reward))
        venv.seed(seed)
        self.model = _model(c, venv, seed)
        rows: list[tuple[Any, ...]] = []
        wall_before, resumed_from = 0.0, 0
        if resume and checkpoint_path is not None and Path(checkpoint_path).exists():
            rows, wall_before = _restore_training(self.model, Path(checkpoint_path))
            resumed_from = int(self.model.num_timesteps)
        t0 = time.perf_counter() - wall_before
        steps = [int(self.model.num_timesteps)]
        last_ckpt = [steps[0]]

        def on_episode(i: int, info: dict[str, Any]) -> None:
            rows.append((steps[0], round(time.perf_counter() - t0, 3), len(rows) + 1, int(info["is_success"]),
                         round(info["episode"]["r"], 4), info["episode"]["l"], info["outcome"]["end"]))

        venv.on_episode = on_episode
        model = self.model

        class Tick(BaseCallback):
            def _on_step(self) -> bool:
                steps[0] = self.num_timesteps
                if on_progress is not None and self.n_calls % 200 == 0:
                    on_progress(self.num_timesteps, len(rows), [r[3] for r in rows[-100:]])
                return True

            def _on_rollout_start(self) -> None:
                # between two rollouts the last one is trained on: a consistent point to resume from
                if checkpoint_path is not None and model.num_timesteps - last_ckpt[0] >= c.checkpoint_every_env_steps:
                    _write_training(model, Path(checkpoint_path), rows, time.perf_counter() - t0)
                    last_ckpt[0] = model.num_timesteps

        remaining = c.total_env_steps - int(self.model.num_timesteps)
        if remaining > 0:
            self.model.learn(total_timesteps=remaining, callback=Tick(), reset_num_timesteps=resumed_from == 0)
        venv.close()
        wall = time.perf_counter() - t0
        if curve_path is not None:
            with atomic_open(curve_path) as fh:
                w = csv.writer(fh)
                w.writerow(["env_steps", "wall_s", "episode", "success", "return", "length", "end"])
                w.writerows(rows)
        last = rows[-200:]
        return {"algorithm": c.algorithm, "env_steps": int(self.model.num_timesteps), "episodes": len(rows),
                "learn_wall_s": wall, "resumed_from_env_steps": resumed_from,
                "last_200_training_success": float(np.mean([r[3] for r in last])) if last else 0.0}

    # ------------------------------------------------------------------ acting
    def continuous_actions(self, obs: np.ndarray) -> np.ndarray:
        """(N, 10) Landing observations (SI units) -> (N, 2) deterministic actions in [-1, 1]."""
        if self.model is None:
            raise ArtifactError("agent sb3 has no policy: train it ('landing run --agent sb3') or load a run folder")
        import torch

        x = np.asarray(obs, dtype=np.float32) / self._scale
        with torch.no_grad():
            act, _ = self.model.policy.predict(x, deterministic=True)
        return np.clip(np.asarray(act, dtype=float).reshape(len(x), 2), -1.0, 1.0)

    def unvisited_pairs(self) -> int:
        return 0  # no tables

    # ------------------------------------------------------------------ worker processes
    def __getstate__(self) -> dict[str, Any]:
        """Sent to the evaluation's worker processes as config and policy arrays (the SB3
        model holds objects that do not pickle); rebuilt there by :meth:`__setstate__`."""
        state = {k: v for k, v in self.__dict__.items() if k != "model"}
        state["_policy"] = None if self.model is None else {
            k: v.detach().cpu().numpy() for k, v in self.model.policy.state_dict().items()}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        policy = state.pop("_policy", None)
        self.__dict__.update(state)
        self.model = None
        if policy is not None:
            self._restore(policy)

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        import torch

        self.model = _model(self.config, _Spaces().env, self.seed, for_loading=True)
        self.model.policy.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in arrays.items()})
        self.model.policy.set_training_mode(False)

    # ------------------------------------------------------------------ artifacts
    def save(self, path: str | os.PathLike[str]) -> None:
        """``path`` (.npz: the policy's tensors, no pickle) and its .json metadata, atomically."""
        if self.model is None:
            raise ArtifactError("agent sb3: nothing to save (not trained)")
        path = Path(path)
        state = {k: v.detach().cpu().numpy() for k, v in self.model.policy.state_dict().items()}
        meta = {"format_version": FORMAT_VERSION, "agent": "sb3", "algorithm": self.config.algorithm,
                "config": asdict(self.config), "seed": self.seed, "case": self.case.name,
                "tensors": {k: list(v.shape) for k, v in state.items()},
                **{k: v for k, v in self.meta.items() if k != "_file"}}
        atomic_write_npz(path, **state)
        write_json(path.with_suffix(".json"), meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str], expect: dict[str, Any] | None = None) -> SB3Agent:
        """A policy saved by :meth:`save`. ``expect``: metadata that must match (``case``; the
        tables' keys ``shape``, ``state_shape``, ``discretizer`` do not apply and are ignored)."""
        from landing.case import get_case

        path = Path(path)
        jpath = path.with_suffix(".json")
        if not path.exists() or not jpath.exists():
            raise ArtifactError(f"agent policy {path} (and {jpath.name}) not found; train with 'landing run --agent sb3'")
        try:
            meta = json.loads(jpath.read_text())
        except (OSError, ValueError) as exc:
            raise ArtifactError(f"{jpath} is not valid JSON ({exc}); the run folder is damaged, retrain") from exc
        if not isinstance(meta, dict) or meta.get("agent") != "sb3":
            raise ArtifactError(f"{jpath} is not an sb3 agent's metadata; evaluate it with the agent that wrote it")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ArtifactError(f"{jpath}: format version {meta.get('format_version')!r}, this landing reads "
                                f"{FORMAT_VERSION}; retrain")
        for key, value in (expect or {}).items():
            if key in ("shape", "state_shape", "discretizer"):
                continue
            if meta.get(key) != value:
                raise ArtifactError(f"{jpath}: {key} is {meta.get(key)!r} but {value!r} was expected; "
                                    f"evaluate it with the case it was trained for")
        if "ensemble_files" in meta:
            members = [cls.load(path.parent / str(f), expect) for f in meta["ensemble_files"]]
            return SB3Ensemble(members, str(meta.get("ensemble_rule", "mean")),  # type: ignore[return-value]
                               {k: v for k, v in meta.items() if k not in ("format_version", "agent", "ensemble_files")})
        try:
            config = SB3Config(**meta["config"])
        except (TypeError, KeyError, ConfigError) as exc:
            raise ArtifactError(f"{jpath}: the agent config is not understood ({exc}); retrain") from None
        try:
            case = get_case(meta["case"])
        except Exception:  # a case renamed in [case_overrides]: the default's scales  # noqa: BLE001
            case = get_case("simulation-rpm1.6")
        rest = {k: v for k, v in meta.items() if k not in ("format_version", "agent", "config", "tensors", "algorithm",
                                                            "seed")}
        agent = cls(config, case, int(meta.get("seed", 0)), rest)
        agent.model = _model(config, _Spaces().env, int(meta.get("seed", 0)), for_loading=True)
        want = agent.model.policy.state_dict()
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:  # noqa: BLE001  (truncated or foreign files: many zip/numpy errors)
            raise ArtifactError(f"{path} is truncated or not an sb3 policy file ({exc}); retrain") from None
        if set(arrays) != set(want) or any(arrays[k].shape != tuple(want[k].shape) for k in want):
            raise ArtifactError(f"{path}: the policy's tensors do not match {config.algorithm}'s network of "
                                f"{config.hidden_layers} x {config.hidden_units}; the file is damaged, retrain")
        if not all(np.isfinite(v).all() for v in arrays.values() if v.dtype.kind == "f"):
            raise ArtifactError(f"{path}: the policy holds NaN or infinite values; retrain")
        agent._restore(arrays)
        agent.meta["_file"] = str(path)
        return agent


class SB3Ensemble:
    """Members flown together: each action is the members' mean (``rule = "mean"``) or
    median (``"vote"``: the continuous counterpart of a majority) of their deterministic actions.
    Saved as a .json naming the members' files (which stay in the run folder) and an empty .npz."""

    def __init__(self, members: list[SB3Agent], rule: str = "mean", meta: dict[str, Any] | None = None) -> None:
        if not members:
            raise ConfigError("an ensemble needs at least one agent")
        if rule not in ("mean", "vote"):
            raise ConfigError(f"ensemble rule {rule!r} is not 'mean' or 'vote'")
        self.members, self.rule = list(members), rule
        self.meta = {**members[0].meta, **(meta or {}), "ensemble_members": len(members), "ensemble_rule": rule}

    def continuous_actions(self, obs: np.ndarray) -> np.ndarray:
        acts = np.stack([m.continuous_actions(obs) for m in self.members])
        return acts.mean(axis=0) if self.rule == "mean" else np.median(acts, axis=0)

    def unvisited_pairs(self) -> int:
        return 0

    def save(self, path: str | os.PathLike[str]) -> None:
        path = Path(path)
        files = [m.meta.get("_file") for m in self.members]
        if any(f is None or Path(f).parent != path.parent for f in files):
            raise ArtifactError("an sb3 ensemble is saved beside its members' files (a run folder); load them from it")
        meta = {"format_version": FORMAT_VERSION, "agent": "sb3", "ensemble_files": [Path(f).name for f in files],
                **{k: v for k, v in self.meta.items() if k != "_file"}}
        atomic_write_npz(path)
        write_json(path.with_suffix(".json"), meta)


def _ensemble(agents: list[SB3Agent], rule: str = "mean") -> SB3Ensemble:
    return SB3Ensemble(agents, rule)


def make_sb3(config: SB3Config, *, case: Any, seed: int = 0, **_: object) -> SB3Agent:
    _sb3()
    return SB3Agent(config, case, seed, meta={"case": case.name})


make_sb3.load = SB3Agent.load  # type: ignore[attr-defined]
make_sb3.trains_itself = True  # type: ignore[attr-defined]
make_sb3.ensemble = _ensemble  # type: ignore[attr-defined]


@landing.hookimpl
def landing_register_agents(register):  # type: ignore[no-untyped-def]
    register("sb3", SB3Config, make_sb3, summary="Stable-Baselines3 PPO / SAC / TD3 / DDPG on the 2D landing task",
             requires={"stable_baselines3": "landing[sb3]", "torch": "landing[sb3]"})
