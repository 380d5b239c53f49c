"""The deck motions' configs and limits: the dataclasses, the tilt, ground and fly-zone checks
and the ship's expected 3-sigma bounds (the factories are in the package's ``__init__``)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import landing
from landing import MAX_DECK_TILT_DEG, ConfigError, PlatformGeometry  # the simulators' tested deck tilt

from . import _waves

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
        raise ConfigError(f"platform motion {owner}: horizontal = {cfg.horizontal!r} must name a platform "
                          f"motion")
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
                raise ConfigError(f"platform motion stewart: {dof}_amplitudes_{unit} and {dof}_periods_s "
                                  f"must have the same length ({len(amps)} != {len(periods)})")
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
        raise ConfigError(f"platform motion ship: sea_state = {v!r} is outside the spectrum's table: WMO sea "
                          f"states {states[0]}..{states[-1]} (Price & Bishop 1974 / STANAG 4194)")


def _tilt(roll_rad: float, pitch_rad: float) -> float:
    """A bound of the tilt acos(cos roll cos pitch) <= hypot(roll, pitch) (spherical Pythagoras)."""
    return math.hypot(roll_rad, pitch_rad)


def _tilt_limit(owner: str, tilt_deg: float, what: str) -> None:
    if tilt_deg > MAX_DECK_TILT_DEG + 1e-9:
        raise ConfigError(f"platform motion {owner}: {what} is {tilt_deg:.1f} deg, beyond the "
                          f"{MAX_DECK_TILT_DEG:g} deg the simulators' deck contacts are tested for; lower "
                          f"the roll and pitch")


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
    if cfg.deck_aft_m:  # the deck's heave: the hull's plus x_aft sin(pitch) ~ x_aft pitch at the deck
        # (pitch about +y, left, takes the bow down and a deck aft up); phasors of cos(x - lag):
        # pitch's sin(x - l5) = cos(x - l5 - pi / 2)
        deck = h3 * np.exp(-1j * l3) + cfg.deck_aft_m * h5 * np.exp(-1j * (l5 + np.pi / 2))
        h3, l3 = np.abs(deck), -np.angle(deck)
    return amp, we, h3, l3, h4, l4, h5, l5


def ship_bounds(cfg: ShipConfig, hs: float, t0: float, speed: float,
                heading_rad: float) -> tuple[float, float]:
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
        raise ConfigError(f"platform motion {owner}: the deck's lowest point goes {-(base + low_rel):.2f} m "
                          f"below the ground (base_height_m = {base:g}); raise base_height_m to at least "
                          f"{-low_rel:.2f}")
    start = min(case.z_init_train_m, case.z_init_eval_m)
    limit = start - START_CLEARANCE_M
    if base + high_rel > limit + 1e-9:
        need = base + high_rel + START_CLEARANCE_M
        raise ConfigError(f"platform motion {owner}: the deck reaches {base + high_rel:.2f} m ({heave_what}: "
                          f"{heave_m:.2f} m), above the fly zone's limit {limit:.2f} m (the case's start "
                          f"height {start:g} m - {START_CLEARANCE_M:g} m); lower the heave or raise "
                          f"case_overrides z_init_eval_m and z_init_train_m to at least {need:.2f}")
    return base
