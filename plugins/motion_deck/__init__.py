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

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import landing
from landing import ConfigError, PlatformGeometry

from . import _waves
from ._deck import Deck, SineSet

__all__ = ["InclineConfig", "StewartConfig", "ShipConfig", "Spectrum", "Deck", "MAX_DECK_TILT_DEG",
           "START_CLEARANCE_M", "ship_bounds"]

# mirrors the simulators' tested contact limit (the deck tilt their contact tests cover)
MAX_DECK_TILT_DEG = 30.0
#: the deck's highest point stays this far below the case's start heights (z_init_*_m)
START_CLEARANCE_M = 0.5
MAX_COMPONENTS = 256


def _number(owner: str, key: str, v: Any, low: float = -math.inf, high: float = math.inf,
            open_low: bool = False) -> None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or v < low or v > high or (open_low and v == low):
        rule = f"{'>' if open_low else '>='} {low:g}" if high == math.inf else f"in [{low:g}, {high:g}]"
        raise ConfigError(f"platform motion {owner}: {key} = {v!r} must be a finite number {rule}")


def _horizontal(owner: str, cfg: Any) -> None:
    if not isinstance(cfg.horizontal, str) or not cfg.horizontal:
        raise ConfigError(f"platform motion {owner}: horizontal = {cfg.horizontal!r} must name a platform motion")
    if cfg.horizontal in ("incline", "stewart", "ship"):
        raise ConfigError(f"platform motion {owner}: horizontal = '{cfg.horizontal}' must be a level motion "
                          f"(static, rpm, eight, ...)")
    if not isinstance(cfg.horizontal_config, dict):
        raise ConfigError(f"platform motion {owner}: horizontal_config must be a table of the "
                          f"'{cfg.horizontal}' motion's keys")
    if cfg.base_height_m is not None:
        _number(owner, "base_height_m", cfg.base_height_m, -100.0, 100.0)


@dataclass(frozen=True, kw_only=True)
class InclineConfig:
    """A static deck tilted by ``roll_deg`` (about x) and ``pitch_deg`` (about y), ZYX order.

    Attributes:
        horizontal, horizontal_config: the level motion carrying the deck and its table.
        base_height_m: height of the platform origin; None: as low as keeps the deck's lowest
            point on or above the ground.
    """

    roll_deg: float = 0.0
    pitch_deg: float = 10.0
    horizontal: str = "static"
    horizontal_config: dict[str, Any] = field(default_factory=dict)
    base_height_m: float | None = None

    def __post_init__(self) -> None:
        _number("incline", "roll_deg", self.roll_deg, -90.0, 90.0)
        _number("incline", "pitch_deg", self.pitch_deg, -90.0, 90.0)
        _horizontal("incline", self)
        _tilt_limit("incline", math.degrees(_tilt(math.radians(self.roll_deg), math.radians(self.pitch_deg))),
                    "the static tilt")


@dataclass(frozen=True, kw_only=True)
class StewartConfig:
    """Heave, roll and pitch each a sum of sines A_i sin(2 pi t / T_i + p_i), phases p_i ~ U(0, 2 pi)
    per trial and per component, like a Stewart-platform test rig.

    Attributes:
        heave_amplitudes_m, heave_periods_s: the heave components (equal lengths; may be empty).
        roll_amplitudes_deg, roll_periods_s; pitch_amplitudes_deg, pitch_periods_s: likewise.
        amplitude_scale: a factor on every amplitude (settable per environment).
        horizontal, horizontal_config, base_height_m: as for ``incline``.
    """

    heave_amplitudes_m: tuple[float, ...] = (0.15, 0.05)
    heave_periods_s: tuple[float, ...] = (5.0, 2.1)
    roll_amplitudes_deg: tuple[float, ...] = (6.0, 2.0)
    roll_periods_s: tuple[float, ...] = (6.5, 2.7)
    pitch_amplitudes_deg: tuple[float, ...] = (4.0, 1.5)
    pitch_periods_s: tuple[float, ...] = (7.5, 3.3)
    amplitude_scale: float = 1.0
    horizontal: str = "static"
    horizontal_config: dict[str, Any] = field(default_factory=dict)
    base_height_m: float | None = None

    def __post_init__(self) -> None:
        for dof in ("heave", "roll", "pitch"):
            unit = "m" if dof == "heave" else "deg"
            amps, periods = getattr(self, f"{dof}_amplitudes_{unit}"), getattr(self, f"{dof}_periods_s")
            if len(amps) != len(periods):
                raise ConfigError(f"platform motion stewart: {dof}_amplitudes_{unit} and {dof}_periods_s must have "
                                  f"the same length ({len(amps)} != {len(periods)})")
            if len(amps) > 16:
                raise ConfigError(f"platform motion stewart: at most 16 {dof} components, got {len(amps)}")
            for i, a in enumerate(amps):
                _number("stewart", f"{dof}_amplitudes_{unit}[{i}]", a, 0.0)
            for i, p in enumerate(periods):
                _number("stewart", f"{dof}_periods_s[{i}]", p, 0.05, 1e4)
        _number("stewart", "amplitude_scale", self.amplitude_scale, 0.0, 100.0)
        _horizontal("stewart", self)
        _tilt_limit("stewart", self.peak_tilt_deg(self.amplitude_scale), "the peak tilt (sum of amplitudes)")

    def peak_tilt_deg(self, scale: float) -> float:
        return math.degrees(_tilt(math.radians(scale * sum(self.roll_amplitudes_deg)),
                                  math.radians(scale * sum(self.pitch_amplitudes_deg))))


class Spectrum(enum.Enum):
    PIERSON_MOSKOWITZ = "pierson-moskowitz"
    JONSWAP = "jonswap"


@dataclass(frozen=True, kw_only=True)
class ShipConfig:
    """A small vessel's deck in a WMO sea state (sources and approximations: docs/DECKS.md).

    Attributes:
        sea_state: WMO sea-state code 2..8 (settable per environment: then the table's mean
            H_s and most probable T_0 of the drawn state).
        significant_wave_height_m, peak_period_s: None: the table's mean H_s and most probable
            modal period of ``sea_state``; else values inside the table's ranges for it.
        spectrum: pierson-moskowitz (fully developed sea) or jonswap (fetch-limited, with
            ``jonswap_gamma``).
        components: wave components (equal-energy bands), random frequency and phase per trial.
        forward_speed_m_s: the ship's speed through the water (encounter frequency).
        wave_heading_deg: wave direction relative to the bow, 180 head seas, 90 beam seas from
            starboard... 0 following seas (settable per environment).
        bow_deg: the ship's x axis in the world frame, degrees from +x (roll is about it).
        deck_aft_m: the deck's distance aft of the centre of flotation (a helideck on the
            stern): its heave adds deck_aft_m x pitch (small angles); 0 at the centre.
        length_m, beam_m, draught_m: the hull (default: a generic 30 m patrol boat).
        roll_period_s, roll_damping_ratio: its natural roll period and roll damping ratio.
        horizontal, horizontal_config, base_height_m: as for ``incline``.
    """

    sea_state: int = 3
    significant_wave_height_m: float | None = None
    peak_period_s: float | None = None
    spectrum: Spectrum = Spectrum.PIERSON_MOSKOWITZ
    jonswap_gamma: float = 3.3
    components: int = 32
    forward_speed_m_s: float = 5.0
    wave_heading_deg: float = 150.0
    bow_deg: float = 0.0
    deck_aft_m: float = 0.0
    length_m: float = 30.0
    beam_m: float = 7.0
    draught_m: float = 1.8
    roll_period_s: float = 5.0
    roll_damping_ratio: float = 0.1
    horizontal: str = "static"
    horizontal_config: dict[str, Any] = field(default_factory=dict)
    base_height_m: float | None = None

    def __post_init__(self) -> None:
        _sea_state(self.sea_state)
        (hlo, hhi, _), (tlo, thi, _) = _waves.SEA_STATES[self.sea_state]
        if self.significant_wave_height_m is not None:
            _number("ship", "significant_wave_height_m", self.significant_wave_height_m, hlo, hhi)
        if self.peak_period_s is not None:
            _number("ship", "peak_period_s", self.peak_period_s, tlo, thi)
        if not isinstance(self.spectrum, Spectrum):
            raise ConfigError(f"platform motion ship: spectrum = {self.spectrum!r} must be one of "
                              f"{', '.join(s.value for s in Spectrum)}")
        _number("ship", "jonswap_gamma", self.jonswap_gamma, 1.0, 7.0)
        if isinstance(self.components, bool) or not isinstance(self.components, int) or not (
                1 <= self.components <= MAX_COMPONENTS):
            raise ConfigError(f"platform motion ship: components = {self.components!r} must be an integer in "
                              f"1..{MAX_COMPONENTS}")
        _number("ship", "forward_speed_m_s", self.forward_speed_m_s, 0.0, 30.0)
        _number("ship", "wave_heading_deg", self.wave_heading_deg, -360.0, 360.0)
        _number("ship", "bow_deg", self.bow_deg, -360.0, 360.0)
        _number("ship", "deck_aft_m", self.deck_aft_m, -self.length_m / 2, self.length_m / 2)
        _number("ship", "length_m", self.length_m, 1.0, 400.0)
        _number("ship", "beam_m", self.beam_m, 0.5, 80.0)
        _number("ship", "draught_m", self.draught_m, 0.1, 30.0)
        _number("ship", "roll_period_s", self.roll_period_s, 1.0, 60.0)
        _number("ship", "roll_damping_ratio", self.roll_damping_ratio, 0.0, 2.0, open_low=True)
        _horizontal("ship", self)
        hs, t0 = self.wave(self.sea_state)
        bounds = ship_bounds(self, hs, t0, self.forward_speed_m_s, math.radians(self.wave_heading_deg))
        _tilt_limit("ship", bounds[1], f"the 3-sigma tilt at sea state {self.sea_state}")

    def wave(self, sea_state: int) -> tuple[float, float]:
        """(H_s, T_0) of ``sea_state``: the config's overrides for its own state, else the table's."""
        (_, _, hmean), (_, _, tmode) = _waves.SEA_STATES[sea_state]
        if sea_state != self.sea_state:
            return hmean, tmode
        return (self.significant_wave_height_m or hmean), (self.peak_period_s or tmode)


def _sea_state(v: Any) -> None:
    states = sorted(_waves.SEA_STATES)
    if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v)
            or int(v) not in _waves.SEA_STATES):
        raise ConfigError(f"platform motion ship: sea_state = {v!r} is outside the spectrum's table: WMO sea states "
                          f"{states[0]}..{states[-1]} (Price & Bishop 1974 / STANAG 4194)")


def _tilt(roll_rad: float, pitch_rad: float) -> float:
    """A bound of the tilt acos(cos roll cos pitch) <= hypot(roll, pitch) (spherical Pythagoras)."""
    return math.hypot(roll_rad, pitch_rad)


def _tilt_limit(owner: str, tilt_deg: float, what: str) -> None:
    if tilt_deg > MAX_DECK_TILT_DEG + 1e-9:
        raise ConfigError(f"platform motion {owner}: {what} is {tilt_deg:.1f} deg, beyond the {MAX_DECK_TILT_DEG:g} "
                          f"deg the simulators' deck contacts are tested for; lower the roll and pitch")


_QUANTILES: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}


def _quantiles(spectrum: Spectrum, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    key = (spectrum.value, float(gamma))
    if key not in _QUANTILES:
        _QUANTILES[key] = _waves.quantile_table(spectrum.value, gamma)
    return _QUANTILES[key]


def _ship_components(cfg: ShipConfig, hs: np.ndarray, t0: np.ndarray, speed: np.ndarray, heading: np.ndarray,
                     u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per environment and component (quantiles ``u`` (N, K)): wave amplitude, encounter frequency,
    and the (gain, lag) of heave, roll and pitch."""
    cdf, x = _quantiles(cfg.spectrum, cfg.jonswap_gamma)
    k = u.shape[-1]
    omega = np.interp(u, cdf, x) * (2 * np.pi / t0)[:, None]
    amp = np.sqrt(2.0 * hs ** 2 / 16.0 / k)[:, None] * np.ones_like(u)
    sp, hd = speed[:, None], heading[:, None]
    we = np.abs(_waves.encounter(omega, sp, hd))
    h3, l3, h5, l5 = _waves.heave_pitch_rao(omega, sp, hd, cfg.length_m, cfg.beam_m, cfg.draught_m)
    h4, l4 = _waves.roll_rao(omega, sp, hd, cfg.draught_m, cfg.roll_period_s, cfg.roll_damping_ratio)
    if cfg.deck_aft_m:  # the deck's heave: the hull's plus the pitch's at the deck, x_aft sin(pitch) ~ x_aft pitch
        # (pitch about +y, left, takes the bow down and a deck aft up); phasors of cos(x - lag):
        # pitch's sin(x - l5) = cos(x - l5 - pi / 2)
        deck = h3 * np.exp(-1j * l3) + cfg.deck_aft_m * h5 * np.exp(-1j * (l5 + np.pi / 2))
        h3, l3 = np.abs(deck), -np.angle(deck)
    return amp, we, h3, l3, h4, l4, h5, l5


def ship_bounds(cfg: ShipConfig, hs: float, t0: float, speed: float, heading_rad: float) -> tuple[float, float]:
    """(3-sigma heave m, 3-sigma tilt deg) of the expected spectrum (256 band midpoints)."""
    u = ((np.arange(256) + 0.5) / 256)[None, :]
    one = np.ones(1)
    amp, _, h3, _, h4, _, h5, _ = _ship_components(cfg, hs * one, t0 * one, speed * one, heading_rad * one, u)
    sd = [math.sqrt(float(np.sum((amp * h) ** 2)) / 2) for h in (h3, h4, h5)]
    return 3 * sd[0], math.degrees(_tilt(3 * sd[1], 3 * sd[2]))


# --------------------------------------------------------------------------- the fly zone
def _base_height(owner: str, cfg: Any, case: landing.TrainingCase, heave_m: float, tilt_deg: float,
                 heave_what: str = "heave") -> float:
    """The origin's height: the config's, or the lowest keeping the deck above the ground; then the
    deck's highest point must stay START_CLEARANCE_M below the case's start heights."""
    geom = PlatformGeometry(size_xy_m=case.platform_size_m)
    tilt = math.radians(tilt_deg)
    reach = geom.size_xy_m / math.sqrt(2) * math.sin(tilt)  # a deck corner's rise or drop
    low_rel = -heave_m + geom.top_height_m * math.cos(tilt) - reach
    high_rel = heave_m + geom.top_height_m + reach
    base = max(0.0, -low_rel) if cfg.base_height_m is None else cfg.base_height_m
    if base + low_rel < -1e-9:
        raise ConfigError(f"platform motion {owner}: the deck's lowest point goes {-(base + low_rel):.2f} m below the "
                          f"ground (base_height_m = {base:g}); raise base_height_m to at least {-low_rel:.2f}")
    start = min(case.z_init_train_m, case.z_init_eval_m)
    limit = start - START_CLEARANCE_M
    if base + high_rel > limit + 1e-9:
        raise ConfigError(f"platform motion {owner}: the deck reaches {base + high_rel:.2f} m ({heave_what}: "
                          f"{heave_m:.2f} m), above the fly zone's limit {limit:.2f} m (the case's start height "
                          f"{start:g} m - {START_CLEARANCE_M:g} m); lower the heave or raise case_overrides "
                          f"z_init_eval_m and z_init_train_m to at least {base + high_rel + START_CLEARANCE_M:.2f}")
    return base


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
        _tilt_limit("incline", tilt, f"the static tilt with roll_deg = {roll_deg:g}, pitch_deg = {pitch_deg:g}")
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
        _tilt_limit("stewart", cfg.peak_tilt_deg(scale), f"the peak tilt (sum of amplitudes) with amplitude_scale "
                                                         f"= {scale:g}")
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

    def draw(mask: np.ndarray, rng: np.random.Generator) -> None:
        m = int(mask.sum())
        quantile[mask] = (np.arange(k)[None, :] + rng.uniform(0.0, 1.0, (m, k))) / k
        wave_phase[mask] = rng.uniform(0.0, 2 * np.pi, (m, k))
        apply(mask)

    sines = SineSet(n_envs, k, draw, {"sea_state": cfg.sea_state, "wave_heading_deg": cfg.wave_heading_deg,
                                      "forward_speed_m_s": cfg.forward_speed_m_s}, apply, check)
    sines.elevation = np.zeros((n_envs, 3, k))  # type: ignore[attr-defined]
    apply(np.ones(n_envs, bool))
    deck = Deck(horizontal, sines, math.radians(cfg.bow_deg))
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
    register("stewart", StewartConfig, make_stewart, summary="Stewart-platform rig: sums of sines in heave, roll, "
                                                             "pitch, random phases")
    register("ship", ShipConfig, make_ship, summary="small vessel's deck in a WMO sea state (PM/JONSWAP spectrum, "
                                                    "heave/roll/pitch RAOs)")
