"""Per-episode randomization of the conditions (domain randomization), seeded and recorded.

``[train.randomize]`` (every training episode) and ``[eval.randomize]`` (every evaluation
trial) hold one sub-table per condition group; each key is a field of that group and its value
a distribution::

    [train.randomize.body]            # the physics' body (mass and inertia, per episode)
    mass_kg = {scale = [0.8, 1.2]}        # uniform factor on the nominal value
    inertia_kg_m2 = {scale = [0.8, 1.2]}  # one factor for the three axes
    [train.randomize.observer]
    delay_samples = {integers = [0, 4]}   # inclusive; 10 ms each at 100 Hz sensing
    noise_position_m = {uniform = [0.0, 0.1]}
    [train.randomize.wind]
    speed_m_s = {uniform = [0.0, 5.0]}
    direction_deg = {uniform = [0.0, 360.0]}
    [train.randomize.motion]          # the platform motion's own parameters
    speed_m_s = {uniform = [0.4, 1.6]}
    sea_state = {integers = [2, 4]}   # e.g. the ship deck's (its wave phases: new every episode)

Distributions: ``uniform = [low, high]``, ``normal = [mean, std]``, ``scale = [low, high]``
(a uniform factor on the nominal value), ``scale_normal = [mean, std]`` (a normal factor),
``integers = [low, high]`` (inclusive). Draws come from a stream of their own per training
seed (or per evaluation batch), so the paper's streams are untouched and a randomized run is
reproducible; every draw is recorded (the episode log, the evaluation JSON). Off by default.

A motion takes per-environment values through ``set_params(mask, **values)`` (the keys in its
``randomizable``); one with ``check_param(key, low, high)`` has every distribution's range
checked against its limits when the randomizer is built (a normal distribution's range is
unbounded), so a draw beyond them is a ConfigError before anything flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError, FeatureError

__all__ = ["RandomizeConfig", "Randomizer", "GROUPS"]

#: group -> fields that can be drawn per episode
GROUPS: dict[str, tuple[str, ...]] = {
    "body": ("mass_kg", "inertia_kg_m2"),
    "observer": ("noise_position_m", "noise_velocity_m_s", "delay_samples", "drop_probability", "sample_every"),
    "wind": ("speed_m_s", "direction_deg", "vertical_m_s"),
    "motion": (),  # any key of the motion's config that the motion can set per environment
}
_KINDS = ("uniform", "normal", "scale", "scale_normal", "integers")
_INTEGER_FIELDS = {"delay_samples", "sample_every"}


def _dist(where: str, spec: Any) -> tuple[str, float, float]:
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in _KINDS):
        raise ConfigError(f"{where} must be one distribution table like {{uniform = [low, high]}} "
                          f"(kinds: {', '.join(_KINDS)}), got {spec!r}")
    kind, args = next(iter(spec.items()))
    if not (isinstance(args, list) and len(args) == 2
            and all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args)):
        raise ConfigError(f"{where}: {kind} needs two finite numbers, got {args!r}")
    a, b = float(args[0]), float(args[1])
    if kind in ("uniform", "scale", "integers") and a > b:
        raise ConfigError(f"{where}: {kind} = [{a:g}, {b:g}] needs low <= high")
    if kind in ("normal", "scale_normal") and b < 0:
        raise ConfigError(f"{where}: {kind} std = {b:g} must be >= 0")
    if kind in ("scale", "scale_normal") and (a if kind == "scale" else a - 4 * b) <= 0:
        raise ConfigError(f"{where}: {kind} factors must stay > 0")
    if kind == "integers" and not (a.is_integer() and b.is_integer()):
        raise ConfigError(f"{where}: integers bounds must be whole numbers, got [{a:g}, {b:g}]")
    return kind, a, b


@dataclass(frozen=True, kw_only=True)
class RandomizeConfig:
    """Per-episode draws of conditions (module docstring); all empty: off."""

    body: dict[str, Any] = field(default_factory=dict)
    observer: dict[str, Any] = field(default_factory=dict)
    wind: dict[str, Any] = field(default_factory=dict)
    motion: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for group, allowed in GROUPS.items():
            table = getattr(self, group)
            if not isinstance(table, dict):
                raise ConfigError(f"randomize.{group} must be a table of field = {{distribution}}, got {table!r}")
            for key, spec in table.items():
                if allowed and key not in allowed:
                    raise ConfigError(f"unknown key 'randomize.{group}.{key}' (randomizable per episode: "
                                      f"{', '.join(allowed)}; other body fields: per scenario with true_body)")
                kind, a, b = _dist(f"randomize.{group}.{key}", spec)
                if key in _INTEGER_FIELDS and kind != "integers":
                    raise ConfigError(f"randomize.{group}.{key} is an integer: use integers = [low, high]")

    @property
    def active(self) -> bool:
        return any(getattr(self, g) for g in GROUPS)

    def items(self) -> list[tuple[str, str, tuple[str, float, float]]]:
        return [(g, k, _dist(f"randomize.{g}.{k}", v)) for g in GROUPS for k, v in getattr(self, g).items()]


def _draw(rng: np.random.Generator, kind: str, a: float, b: float, nominal: np.ndarray) -> np.ndarray:
    m = len(nominal)
    if kind == "uniform":
        return rng.uniform(a, b, m)
    if kind == "normal":
        return rng.normal(a, b, m)
    if kind == "integers":
        return rng.integers(int(a), int(b), m, endpoint=True).astype(float)
    factor = rng.uniform(a, b, m) if kind == "scale" else rng.normal(a, b, m)
    return nominal * factor


def _support(kind: str, a: float, b: float, nominal: np.ndarray) -> tuple[float, float]:
    """The range of values a distribution draws (a normal one: unbounded)."""
    if kind in ("uniform", "integers"):
        return a, b
    if kind == "scale":
        return float(np.min(nominal)) * a, float(np.max(nominal)) * b
    return -math.inf, math.inf


class Randomizer:
    """Draws and applies a :class:`RandomizeConfig` to the masked environments of a vehicle."""

    def __init__(self, config: RandomizeConfig, vehicle: Any) -> None:
        self.config, self.items = config, config.items()
        veh = vehicle
        if config.body and "mass-properties" not in getattr(veh.sim, "features", ()):
            raise FeatureError("per-episode body randomization needs a simulator that can change mass and inertia "
                               "per environment (features: mass-properties; in-tree: mujoco, pybullet)")
        if config.motion:
            setter = getattr(veh.motion, "set_params", None)
            names = getattr(veh.motion, "randomizable", ())
            if setter is None:
                raise FeatureError(f"the platform motion {type(veh.motion).__name__} cannot take parameters per "
                                   f"environment (no set_params); randomize the motion per scenario instead")
            bad = sorted(set(config.motion) - set(names))
            if bad:
                raise ConfigError(f"unknown key 'randomize.motion.{bad[0]}' (this motion draws: {', '.join(names)})")
            check = getattr(veh.motion, "check_param", None)
            for group, key, (kind, a, b) in self.items:
                if group == "motion" and check is not None:  # the motion's limits, before anything flies
                    check(key, *_support(kind, a, b, np.asarray(veh.motion.param(key), dtype=float)))
        self.keys = [f"{g}.{k}" for g, k, _ in self.items]
        for group, key, (kind, _a, b) in self.items:
            if (group, key) == ("observer", "delay_samples") and kind == "integers":
                veh.observer.reserve_delay(int(b))  # the ring is sized once, before training starts

    def apply(self, vehicle: Any, mask: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Draw for the masked environments (in index order) and apply; returns key -> values."""
        mask = np.asarray(mask, dtype=bool)
        m = int(mask.sum())
        if m == 0 or not self.items:
            return {}
        veh = vehicle
        out: dict[str, np.ndarray] = {}
        body = veh.true_vehicle
        nominal = {"body.mass_kg": np.full(m, body.mass_kg),
                   "body.inertia_kg_m2": np.full(m, 1.0),
                   "wind.speed_m_s": veh.wind.mean_speed_m_s[mask], "wind.direction_deg": veh.wind.direction_deg[mask],
                   "wind.vertical_m_s": veh.wind.mean_vertical_m_s[mask]}
        for name in GROUPS["observer"]:
            nominal[f"observer.{name}"] = veh.observer.param(name)[mask].astype(float)
        for group, key, (kind, a, b) in self.items:
            full = f"{group}.{key}"
            base = nominal.get(full)
            if base is None:  # motion parameters: the factor applies to the motion's current value
                base = np.asarray(veh.motion.param(key), dtype=float)[mask]
            out[full] = _draw(rng, kind, a, b, base)
        if "body.mass_kg" in out or "body.inertia_kg_m2" in out:
            mass = out.get("body.mass_kg", nominal["body.mass_kg"])
            factor = out.get("body.inertia_kg_m2", nominal["body.inertia_kg_m2"])
            if "body.inertia_kg_m2" in out and self._kind("body", "inertia_kg_m2") in ("uniform", "normal"):
                raise ConfigError("randomize.body.inertia_kg_m2: use scale or scale_normal (a factor on the inertia)")
            if np.any(mass <= 0) or np.any(factor <= 0):
                raise ConfigError("randomize.body: a draw made the mass or inertia <= 0; narrow the distribution")
            inertia = np.asarray(body.inertia_kg_m2, dtype=float)[None, :] * factor[:, None]
            veh.sim.set_mass_properties(mask, mass, inertia)
        obs = {k.split(".", 1)[1]: v for k, v in out.items() if k.startswith("observer.")}
        if obs:
            veh.observer.set_params(mask, **obs)
        if any(k.startswith("wind.") for k in out):
            veh.wind.set_mean(mask, out.get("wind.speed_m_s", nominal["wind.speed_m_s"]),
                              out.get("wind.direction_deg", nominal["wind.direction_deg"]),
                              out.get("wind.vertical_m_s", nominal["wind.vertical_m_s"]))
            veh.refresh_disturbance()
        motion = {k.split(".", 1)[1]: v for k, v in out.items() if k.startswith("motion.")}
        if motion:
            veh.motion.set_params(mask, **motion)
        return out

    def _kind(self, group: str, key: str) -> str:
        return next(kind for g, k, (kind, _, _) in self.items if g == group and k == key)
