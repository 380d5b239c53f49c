"""Touchdown outcomes and the ``clean`` success definition (``[eval.touchdown]``).

Two success definitions side by side: ``success``, the paper's (the geometric touchdown with
the vehicle centre over the platform, :mod:`landing.evaluation`, unchanged), and ``clean``: the
paper's AND on the deck at the end of the post-touchdown phase (and it stayed there: no bounce
off the deck, no slide, no tip-over) AND within the limits below on the vertical and
horizontal speed at first contact, the tilt at contact and the peak contact normal force. The per-trial figures come from the vehicle layer's contact record
(:class:`landing.vehicle.contact.ContactRecord`); the limits and their sources are in docs/TOUCHDOWN.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..deck import deck_matrix, to_deck_frame
from ..errors import ConfigError
from ..vehicle.contact import LandDetectorConfig

__all__ = ["TouchdownConfig", "judge", "record_outcomes", "FIGURES", "touchdown_summary"]

# per-trial touchdown figures (keys of run_trials' outcome), summarised by median and p95
# td_deck_heave_m_s: the deck's own vertical speed at the first contact; td_deck_heave_mean_m_s: its
# mean over the trial up to then (a touchdown timed to a quiescent period has the first well below
# the second; on a deck that does not heave both are 0)
FIGURES = ("td_v_down_m_s", "td_v_horizontal_m_s", "td_tilt_deg", "td_peak_force_n", "td_impulse_n_s",
           "td_final_offset_m", "td_max_tilt_deg", "td_peak_step_force_n", "td_deck_heave_m_s",
           "td_deck_heave_mean_m_s")
FLAGS = ("td_bounced", "td_slid_off", "td_tipped", "td_on_deck")


@dataclass(frozen=True, kw_only=True)
class TouchdownConfig:
    """The post-touchdown phase and the ``clean`` limits (``[eval.touchdown]``).

    Attributes:
        post_touchdown_s, idle_thrust_fraction, disarm_delay_s, bounce_clearance_m,
            impulse_window_s: the land
            detector and the phase after first contact (:class:`landing.vehicle.contact.LandDetectorConfig`).
        max_v_down_m_s: vertical speed into the deck at first contact, m/s (default 0.5:
            ArduCopter's final-descent ``LAND_SPEED`` default, the sink rate an autopilot lands
            any frame at; PX4's ``MPC_LAND_SPEED`` default is 0.7).
        max_v_horizontal_m_s: horizontal speed over the deck at first contact, m/s (default
            0.5: well inside the speed at which a Hummingbird-sized box catching an edge tips
            over, sqrt(2 g (sqrt(w^2 + h^2) - h)) = 0.60 m/s for its 0.1 x 0.12 m box).
        max_tilt_deg: tilt relative to the deck at first contact, degrees (default 15: below
            the ~19 degrees at which a Hummingbird rotor disc reaches the deck before its body).
        max_peak_force_weights: peak contact normal force in vehicle weights (default 3.0: the
            limit landing load factor of 14 CFR 27.473-style rotorcraft landing-gear design,
            n = 3 g order; docs/TOUCHDOWN.md).
        tip_tilt_deg: tilt that counts as tipped over during the post-touchdown phase, degrees;
            None (default): the collision box's static stability angle, atan(half width /
            half height) (39.8 degrees for the Hummingbird).
    """

    post_touchdown_s: float = 1.5
    idle_thrust_fraction: float = 0.12
    disarm_delay_s: float = 1.0
    bounce_clearance_m: float = 0.01
    impulse_window_s: float = 0.1
    max_v_down_m_s: float = 0.5
    max_v_horizontal_m_s: float = 0.5
    max_tilt_deg: float = 15.0
    max_peak_force_weights: float = 3.0
    tip_tilt_deg: float | None = None

    def __post_init__(self) -> None:
        self.land_detector()  # validates its five fields
        for name in ("max_v_down_m_s", "max_v_horizontal_m_s", "max_peak_force_weights"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= 1000):
                raise ConfigError(f"eval.touchdown: {name} = {v!r} must be a number in (0, 1000]")
        if not (isinstance(self.max_tilt_deg, (int, float)) and 0 < self.max_tilt_deg <= 90):
            raise ConfigError(f"eval.touchdown: max_tilt_deg = {self.max_tilt_deg!r} must be in (0, 90]")
        if self.tip_tilt_deg is not None and not (isinstance(self.tip_tilt_deg, (int, float))
                                                  and 0 < self.tip_tilt_deg <= 180):
            raise ConfigError(f"eval.touchdown: tip_tilt_deg = {self.tip_tilt_deg!r} must be in (0, 180] "
                              "or left out (the box's static stability angle)")

    def land_detector(self) -> LandDetectorConfig:
        try:
            return LandDetectorConfig(post_touchdown_s=self.post_touchdown_s,
                                      idle_thrust_fraction=self.idle_thrust_fraction,
                                      disarm_delay_s=self.disarm_delay_s, bounce_clearance_m=self.bounce_clearance_m,
                                      impulse_window_s=self.impulse_window_s)
        except ConfigError as exc:
            raise ConfigError(f"eval.touchdown: {exc}") from exc

    def tip_rad(self, box_half_m: np.ndarray) -> float:
        if self.tip_tilt_deg is not None:
            return math.radians(self.tip_tilt_deg)
        return float(math.atan2(min(box_half_m[0], box_half_m[1]), box_half_m[2]))


def record_outcomes(rec: Any, position_m: np.ndarray, platform_position_m: np.ndarray, platform_size_m: float,
                    tip_rad: float, rows: np.ndarray,
                    platform_quaternion_wxyz: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per-trial outcomes (``td_*``, (N,) arrays) of a :class:`landing.vehicle.contact.ContactRecord`
    at the end of the post-touchdown phase, the vehicle and platform then at ``position_m`` and
    ``platform_position_m`` (N, 3); only ``rows`` count as trials with a touchdown (the others:
    NaN and False). On the deck at the end: in contact, centre over the platform square, not
    tipped. Tipped: the tilt after first contact exceeded ``tip_rad``. Slid off: touched, not
    tipped, and not in contact over the square at the end. A tilted deck
    (``platform_quaternion_wxyz``, deck to world): the offset in the deck's plane (the record's
    velocities and tilts already are the deck's, :class:`landing.vehicle.simulated.SimulatedVehicle`)."""
    touched = rows & rec.touched
    nan = np.full(len(touched), np.nan)
    if platform_quaternion_wxyz is None:
        off_xy = position_m[:, :2] - platform_position_m[:, :2]
    else:
        R = deck_matrix(platform_quaternion_wxyz)
        off_xy = to_deck_frame(R, platform_position_m, position_m)[:, :2]
    over_deck = (np.abs(off_xy) <= platform_size_m / 2).all(axis=1)
    tipped = touched & (rec.max_tilt_rad > tip_rad)
    on_deck = touched & rec.in_contact & over_deck & ~tipped
    out = {
        "td_first_time_s": np.where(touched, rec.first_time_s, nan),
        "td_v_down_m_s": np.where(touched, rec.v_down_m_s, nan),
        "td_v_horizontal_m_s": np.where(touched, rec.v_horizontal_m_s, nan),
        "td_tilt_deg": np.where(touched, np.degrees(rec.tilt_rad), nan),
        "td_max_tilt_deg": np.where(touched, np.degrees(rec.max_tilt_rad), nan),
        "td_final_offset_m": np.where(touched, np.linalg.norm(off_xy, axis=1), nan),
        "td_bounced": touched & rec.bounced,
        "td_tipped": tipped,
        "td_slid_off": touched & ~tipped & ~(rec.in_contact & over_deck),
        "td_on_deck": on_deck,
    }
    if rec.forces:
        out["td_peak_force_n"] = np.where(touched, rec.peak_force_n, nan)
        out["td_impulse_n_s"] = np.where(touched, rec.impulse_n_s, nan)
        out["td_peak_step_force_n"] = np.where(touched, rec.peak_step_force_n, nan)
    return out


def judge(out: dict[str, np.ndarray], config: TouchdownConfig, weight_n: float) -> dict[str, np.ndarray]:
    """The criteria per trial: ``hard`` (vertical speed or peak force over its limit),
    ``fast`` (horizontal speed), ``tilted`` (tilt at contact), ``off_deck`` (did not stay on the
    deck: bounced off it, slid off, tipped over, or not on it at the end of the phase) and
    ``clean`` (the paper's success and none of them). A figure the engine did not give (NaN
    peak force without ``contact_force``) passes its criterion."""
    def over(key: str, limit: float) -> np.ndarray:
        x = np.asarray(out[key], dtype=float)
        return np.isfinite(x) & (x > limit)

    touched = np.isfinite(np.asarray(out["td_v_down_m_s"], dtype=float))
    hard = over("td_v_down_m_s", config.max_v_down_m_s) | over("td_peak_force_n", config.max_peak_force_weights
                                                                * weight_n)
    fast = over("td_v_horizontal_m_s", config.max_v_horizontal_m_s)
    tilted = over("td_tilt_deg", config.max_tilt_deg)
    off_deck = ~np.asarray(out["td_on_deck"], dtype=bool) | np.asarray(out["td_bounced"], dtype=bool) \
        | np.asarray(out["td_slid_off"], dtype=bool) | np.asarray(out["td_tipped"], dtype=bool)
    clean = np.asarray(out["success"], dtype=bool) & touched & ~hard & ~fast & ~tilted & ~off_deck
    return {"hard": hard, "fast": fast, "tilted": tilted, "off_deck": off_deck, "clean": clean}


def _stat(x: np.ndarray, q: float) -> float | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if len(x) else None


def touchdown_summary(outcome: dict[str, Any]) -> dict[str, Any]:
    """Clean rate, outcome rates over the trials, and median / p95 of every touchdown figure
    over the trials with a first contact (JSON-ready)."""
    if "clean" not in outcome:
        return {}
    n = len(outcome["clean"])
    out: dict[str, Any] = {"clean_rate": float(np.mean(outcome["clean"])) if n else 0.0}
    for k in FLAGS:
        out[k[3:] + "_rate"] = float(np.mean(outcome[k])) if n else 0.0
    for k in ("hard", "fast", "tilted"):
        out[k + "_rate"] = float(np.mean(outcome["td_" + k])) if n else 0.0
    for k in FIGURES:
        if k in outcome:  # the deck's heave figures come from the trial loop, not the contact record
            out[k[3:]] = {"median": _stat(outcome[k], 50), "p95": _stat(outcome[k], 95)}
    out["engine_first_contact_rate"] = float(np.mean(outcome["td_engine_first"])) if n else 0.0
    geo = np.asarray(outcome["touchdown"], dtype=bool)
    eng = np.asarray(outcome["td_engine_first"], dtype=bool)
    out["first_contact_agreement"] = float(np.mean(geo == eng)) if n else 1.0
    lag = np.asarray(outcome["td_contact_lag_s"], dtype=float)
    out["contact_lag_s"] = {"median": _stat(lag, 50), "p95": _stat(np.abs(lag), 95)}
    return out
