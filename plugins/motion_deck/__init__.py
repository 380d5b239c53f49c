"""Decks that heave, roll and pitch: ``incline``, ``stewart``, ``ship`` (issue 22, docs/DECKS.md).

Each is a registered platform motion that combines a deck attitude and heave with a level
horizontal motion: ``horizontal`` names any registered motion (``static``, ``rpm``, ``eight``
or a third party's) and ``horizontal_config`` is its table, built through the registry the
caller passes in the factory context (the installed plugins' if none). The horizontal
motion's per-episode keys (``speed_m_s`` ...) stay settable beside the deck's own.

* ``incline``: a static tilted deck (``roll_deg``, ``pitch_deg``).
* ``stewart``: sums of sines in heave, roll and pitch with random phases per trial, like a
  Stewart-platform test rig.
* ``ship``: a small vessel's deck in a WMO sea state: a Pierson-Moskowitz or JONSWAP spectrum
  discretised into components with random frequencies and phases per trial, through the
  vessel's heave, roll and pitch responses at its forward speed and heading (sources and
  approximations: :mod:`landing.plugins.motion_deck._waves`).

Limits, checked when the motion is built (before anything flies), one-line ConfigErrors:
the deck's tilt within :data:`MAX_DECK_TILT_DEG` (exact for ``incline``, the sum of the
amplitudes for ``stewart``, a 3-sigma bound of roll and pitch for ``ship``, combined as
hypot(roll, pitch), which bounds acos(cos roll cos pitch)); the deck's lowest point above the
ground and its highest point at least :data:`START_CLEARANCE_M` below the case's start heights
(heave: the sum of amplitudes for ``stewart``, 3 sigma for ``ship``); a sea state inside the
table.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import landing
from landing import ConfigError

from ._configs import (
    MAX_DECK_TILT_DEG,
    START_CLEARANCE_M,
    InclineConfig,
    ShipConfig,
    Spectrum,
    StewartConfig,
    _base_height,
    _number,
    _sea_state,
    _ship_components,
    _tilt,
    _tilt_limit,
    ship_bounds,
)
from ._deck import Deck, SineSet

TILT_GRID_S = 0.05  # the ship's per-trial tilt check samples its window this finely
TILT_MARGIN_DEG = 0.1  # what a peak between two samples can add (tilt rates of tens of deg/s at most)
MAX_REDRAWS = 100

__all__ = ["InclineConfig", "StewartConfig", "ShipConfig", "Spectrum", "Deck", "MAX_DECK_TILT_DEG",
           "START_CLEARANCE_M", "ship_bounds"]

def _build_horizontal(owner: str, cfg: Any, n_envs: int, case: landing.TrainingCase, registry: Any) -> Any:
    if registry is None:
        from landing.registry import build_registry

        registry = build_registry()
    from landing.tables import from_dict

    comp = registry.get("platform_motion", cfg.horizontal)
    hcfg = from_dict(comp.config_type, cfg.horizontal_config, f"{owner}.horizontal_config")
    motion = registry.build("platform_motion", cfg.horizontal, hcfg, n_envs=n_envs, case=case)
    if not motion.state(np.zeros(n_envs)).level:
        raise ConfigError(f"platform motion {owner}: horizontal = '{cfg.horizontal}' tilts its deck; "
                          f"choose a level motion (static, rpm, eight, ...)")
    return motion


# --------------------------------------------------------------------------- factories
# Each environment's origin height follows its own parameters (a sea state drawn per episode
# lifts its own deck); a value of a key is checked (tilt, ground, fly zone) before it is used.
def make_incline(config: InclineConfig, *, n_envs: int, case: landing.TrainingCase, registry: Any = None,
                 **_: object) -> Deck:
    horizontal = _build_horizontal("incline", config, n_envs, case, registry)
    cfg = config

    def limits(roll_deg: float, pitch_deg: float) -> float:
        tilt = math.degrees(_tilt(math.radians(roll_deg), math.radians(pitch_deg)))
        _tilt_limit("incline", tilt,
                    f"the static tilt with roll_deg = {roll_deg:g}, pitch_deg = {pitch_deg:g}")
        return _base_height("incline", cfg, case, 0.0, tilt)

    def check(key: str, low: float, high: float) -> None:
        for v in (low, high):
            _number("incline", key, v, -90.0, 90.0)
            limits(*((v, cfg.pitch_deg) if key == "roll_deg" else (cfg.roll_deg, v)))

    def apply(mask: np.ndarray) -> None:
        roll, pitch = sines.values["roll_deg"][mask], sines.values["pitch_deg"][mask]
        sines.amp[mask, 1, 0], sines.amp[mask, 2, 0] = np.radians(roll), np.radians(pitch)
        sines.base[mask] = [limits(r, p) for r, p in zip(roll, pitch)]

    sines = SineSet(n_envs, 1, lambda mask, rng: None, {"roll_deg": cfg.roll_deg, "pitch_deg": cfg.pitch_deg},
                    apply, check)
    sines.ph[:] = np.pi / 2  # A sin(0 t + pi / 2) = A: a constant angle
    apply(np.ones(n_envs, bool))
    return Deck(horizontal, sines)


def make_stewart(config: StewartConfig, *, n_envs: int, case: landing.TrainingCase, registry: Any = None,
                 **_: object) -> Deck:
    horizontal = _build_horizontal("stewart", config, n_envs, case, registry)
    cfg = config
    dofs = ((np.asarray(cfg.heave_amplitudes_m, float), np.asarray(cfg.heave_periods_s, float)),
            (np.radians(cfg.roll_amplitudes_deg), np.asarray(cfg.roll_periods_s, float)),
            (np.radians(cfg.pitch_amplitudes_deg), np.asarray(cfg.pitch_periods_s, float)))
    k = max(1, max(len(a) for a, _ in dofs))

    def limits(scale: float) -> float:
        _tilt_limit("stewart", cfg.peak_tilt_deg(scale),
                    f"the peak tilt (sum of amplitudes) with amplitude_scale = {scale:g}")
        return _base_height("stewart", cfg, case, scale * float(dofs[0][0].sum()), cfg.peak_tilt_deg(scale),
                            f"peak heave (sum of amplitudes) with amplitude_scale = {scale:g}")

    def check(key: str, low: float, high: float) -> None:
        for v in (low, high):
            _number("stewart", key, v, 0.0, 100.0)
        limits(high)  # the bounds grow with the scale

    def apply(mask: np.ndarray) -> None:
        scale = sines.values["amplitude_scale"][mask]
        for i, (a, _p) in enumerate(dofs):
            sines.amp[mask, i, :len(a)] = scale[:, None] * a
        sines.base[mask] = [limits(v) for v in scale]

    def draw(mask: np.ndarray, rng: np.random.Generator) -> None:
        sines.ph[mask] = rng.uniform(0.0, 2 * np.pi, (int(mask.sum()), 3, k))

    sines = SineSet(n_envs, k, draw, {"amplitude_scale": cfg.amplitude_scale}, apply, check)
    for i, (_a, p) in enumerate(dofs):
        sines.w[:, i, :len(p)] = 2 * np.pi / p
    apply(np.ones(n_envs, bool))
    return Deck(horizontal, sines)


def make_ship(config: ShipConfig, *, n_envs: int, case: landing.TrainingCase, registry: Any = None,
              **_: object) -> Deck:
    horizontal = _build_horizontal("ship", config, n_envs, case, registry)
    cfg, k = config, config.components
    quantile = (np.arange(k)[None, :] + 0.5) / k * np.ones((n_envs, 1))
    wave_phase = np.zeros((n_envs, k))
    cache: dict[tuple[int, float, float], float] = {}

    def limits(state: int, speed: float, heading_deg: float) -> float:
        key = (state, speed, heading_deg)
        if key not in cache:
            what = f"sea state {state}, wave_heading_deg = {heading_deg:g}, forward_speed_m_s = {speed:g}"
            hs, t0 = cfg.wave(state)
            heave, tilt = ship_bounds(cfg, hs, t0, speed, math.radians(heading_deg))
            _tilt_limit("ship", tilt, f"the 3-sigma tilt at {what}")
            cache[key] = _base_height("ship", cfg, case, heave, tilt, f"3-sigma heave at {what}")
        return cache[key]

    def check(key: str, low: float, high: float) -> None:
        if key == "sea_state":
            for v in (low, high):
                _sea_state(float(v))
            for state in range(int(low), int(high) + 1):
                limits(state, cfg.forward_speed_m_s, cfg.wave_heading_deg)
            return
        span = (-360.0, 360.0) if key == "wave_heading_deg" else (0.0, 30.0)
        for v in (low, high):
            _number("ship", key, v, *span)
        for v in np.linspace(low, high, 73):  # 5-degree steps over a full turn, at least
            if key == "wave_heading_deg":
                limits(cfg.sea_state, cfg.forward_speed_m_s, float(v))
            else:
                limits(cfg.sea_state, float(v), cfg.wave_heading_deg)

    def apply(mask: np.ndarray) -> None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        states = np.rint(sines.values["sea_state"][idx]).astype(int)
        speed, heading = sines.values["forward_speed_m_s"][idx], sines.values["wave_heading_deg"][idx]
        sines.base[idx] = [limits(int(a), float(b), float(c)) for a, b, c in zip(states, speed, heading)]
        waves = np.array([cfg.wave(int(s)) for s in states]).reshape(-1, 2)
        amp, we, h3, l3, h4, l4, h5, l5 = _ship_components(cfg, waves[:, 0], waves[:, 1], speed,
                                                           np.radians(heading), quantile[idx])
        eps = wave_phase[idx]
        # heave and roll respond to the elevation a cos(.), pitch to the slope, a quarter period on
        # (Jensen et al.): A sin(x + pi/2 - lag) = A cos(x - lag)
        sines.amp[idx] = np.stack([amp * h3, amp * h4, amp * h5], 1)
        sines.w[idx] = we[:, None, :]
        sines.ph[idx] = np.stack([eps + np.pi / 2 - l3, eps + np.pi / 2 - l4, eps - l5], 1)
        sines.elevation[idx] = np.stack([amp, we, eps + np.pi / 2], 1)

    window = np.arange(0.0, max(60.0, 2 * max(case.t_max_train_s, case.t_max_eval_s) + 10.0), TILT_GRID_S)
    counts = {"draws": 0, "redrawn": 0}

    def too_steep(idx: np.ndarray) -> np.ndarray:
        """The environments among ``idx`` whose deck would tilt beyond the limit within the window."""
        a = sines.amp[idx]
        hard = np.degrees(np.hypot(np.abs(a[:, 1]).sum(-1), np.abs(a[:, 2]).sum(-1)))
        out = np.zeros(idx.size, bool)
        for j in np.flatnonzero(hard > MAX_DECK_TILT_DEG - TILT_MARGIN_DEG):  # only where the sums could
            i = idx[j]
            ang = (sines.amp[i, 1:, None, :] * np.sin(sines.w[i, 1:, None, :] * window[:, None]
                                                      + sines.ph[i, 1:, None, :])).sum(-1)  # (2, T)
            tilt = np.degrees(np.arccos(np.clip(np.cos(ang[0]) * np.cos(ang[1]), -1.0, 1.0)))
            out[j] = tilt.max() > MAX_DECK_TILT_DEG - TILT_MARGIN_DEG
        return out

    def draw(mask: np.ndarray, rng: np.random.Generator) -> None:
        # a trial whose deck would tilt beyond the simulators' limit within the window is drawn
        # again (its frequencies and phases): the tail of the sea is cut there, never flown
        idx = np.flatnonzero(mask)
        counts["draws"] += idx.size
        for _ in range(MAX_REDRAWS):
            m = idx.size
            quantile[idx] = (np.arange(k)[None, :] + rng.uniform(0.0, 1.0, (m, k))) / k
            wave_phase[idx] = rng.uniform(0.0, 2 * np.pi, (m, k))
            sub = np.zeros(n_envs, bool)
            sub[idx] = True
            apply(sub)
            idx = idx[too_steep(idx)]
            if idx.size == 0:
                return
            counts["redrawn"] += idx.size
        state = int(sines.values["sea_state"][idx[0]])
        raise ConfigError(f"platform motion ship: sea state {state} tilted the deck beyond "
                          f"{MAX_DECK_TILT_DEG:g} deg within an episode in {MAX_REDRAWS} draws in a row; "
                          f"lower the sea state or change wave_heading_deg")

    sines = SineSet(n_envs, k, draw, {"sea_state": cfg.sea_state, "wave_heading_deg": cfg.wave_heading_deg,
                                      "forward_speed_m_s": cfg.forward_speed_m_s}, apply, check)
    sines.elevation = np.zeros((n_envs, 3, k))  # type: ignore[attr-defined]
    apply(np.ones(n_envs, bool))
    deck = Deck(horizontal, sines, math.radians(cfg.bow_deg))
    deck.draw_counts = counts  # type: ignore[attr-defined]  # trials drawn, and drawn again for the tilt
    deck.wave_elevation = lambda t_s: _elevation(sines, t_s)  # type: ignore[attr-defined]
    return deck


def _elevation(sines: SineSet, t_s: Any) -> np.ndarray:
    """(..., N) the sea surface elevation (m) at the ship, in encounter time, before the RAOs."""
    e = sines.elevation  # type: ignore[attr-defined]
    t = np.asarray(t_s, dtype=float)[..., None]
    return (e[:, 0] * np.sin(e[:, 1] * t + e[:, 2])).sum(-1)


@landing.hookimpl
def landing_register_platform_motions(register):  # type: ignore[no-untyped-def]
    register("incline", InclineConfig, make_incline, summary="static tilted deck (roll_deg, pitch_deg) on a "
                                                             "horizontal motion")
    register("stewart", StewartConfig, make_stewart,
             summary="Stewart-platform rig: sums of sines in heave, roll, pitch, random phases")
    register("ship", ShipConfig, make_ship,
             summary="small vessel's deck in a WMO sea state (PM/JONSWAP spectrum, heave/roll/pitch RAOs)")
