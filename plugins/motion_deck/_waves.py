"""Sea states, wave spectra and a small vessel's response: the physics of the ``ship`` motion.

Sea states (:data:`SEA_STATES`): the open-ocean North Atlantic table of Price & Bishop,
"Probabilistic Theory of Ship Dynamics" (Chapman and Hall, 1974), adopted by NATO STANAG 4194
(1983) and reproduced in Fossen, "Handbook of Marine Craft Hydrodynamics and Motion Control"
(Wiley, 2nd ed. 2021, the table of sea-state codes): per WMO sea-state code, the range and mean
of the significant wave height H_s and the range and most probable value of the modal (peak)
period T_0. Codes 0-1 have no modal period in the table and code 9 no upper bound, so the
table here is codes 2-8.

Spectra, both written in the normalised frequency x = omega / omega_0 so that one quantile
table serves every sea state (S(omega) = H_s^2 / omega_0 * s(x)):

* Pierson-Moskowitz in its two-parameter (modified, ITTC / Bretschneider) form
  S(omega) = 5/16 H_s^2 omega_0^4 omega^-5 exp(-5/4 (omega_0 / omega)^4), whose variance is
  exactly H_s^2 / 16;
* JONSWAP: the same times gamma^exp(-(x - 1)^2 / (2 sigma^2)) with sigma = 0.07 (x <= 1),
  0.09 (x > 1), peak enhancement gamma (3.3 the mean JONSWAP value), renormalised numerically
  to the variance H_s^2 / 16 (DNV-RP-C205, section 3.5.5).

Discretisation: ``components`` equal-energy bands of the spectrum on [0.2, 5] omega_0 (0.2 %
of a Pierson-Moskowitz sea's energy lies above 5 omega_0; the band's variance is set to
H_s^2 / 16), each with amplitude sqrt(2 H_s^2 / 16 / K) and a frequency drawn uniformly in
energy within its band, and a phase uniform in [0, 2 pi), per trial. So the elevation's
variance is H_s^2 / 16 by construction and the frequencies differ between trials (no repeat
period).

Vessel response (the RAOs, per metre of wave amplitude), after Jensen, Mansour & Olsen,
"Estimation of ship motions using closed-form expressions", Ocean Engineering 31 (2004)
61-85, as used in Fossen's MSS toolbox (``waveresponse345``):

* heave and pitch: their closed-form expressions for a homogeneously loaded box-shaped hull
  (length L, beam B, draught T), forward speed U and heading beta (beta = 180 deg head seas):
  the encounter frequency omega_e = omega - k U cos(beta), the excitation F (heave) and G
  (pitch) and the one-degree-of-freedom responses with natural frequency sqrt(g / (2 T)) and
  the damping ratio of the paper;
* roll: a one-degree-of-freedom oscillator (natural period T_4, damping ratio zeta_4) excited
  by the effective wave slope k |sin beta| exp(-k T) (the Froude-Krylov long-wave excitation,
  attenuated with depth like the paper's heave excitation). This replaces Jensen et al.'s
  roll, whose damping-based excitation grows without bound at low encounter frequency when
  the damping is a constant.

What is approximated: a box hull, not a measured RAO of a particular boat; linear
superposition (small motions); long-crested waves from one direction; no surge, sway or yaw;
pitch and heave uncoupled; the deck at the centre of flotation (its heave is the hull's);
forward speed enters only through the encounter frequency (the platform's horizontal path is
the horizontal motion's, the deck seen in a frame moving with the ship's mean speed); a
negative encounter frequency (fast following seas) is flown as its magnitude.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SEA_STATES", "SPECTRA", "quantile_table", "heave_pitch_rao", "roll_rao", "GRAVITY_M_S2"]

GRAVITY_M_S2 = 9.81

#: WMO code -> (H_s low, H_s high, H_s mean) m, (T_0 low, T_0 high, T_0 most probable) s
SEA_STATES: dict[int, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    2: ((0.1, 0.5, 0.3), (3.3, 12.8, 7.5)),
    3: ((0.5, 1.25, 0.88), (5.0, 14.8, 7.5)),
    4: ((1.25, 2.5, 1.88), (6.1, 15.2, 8.8)),
    5: ((2.5, 4.0, 3.25), (8.3, 15.5, 9.7)),
    6: ((4.0, 6.0, 5.0), (9.8, 16.2, 12.4)),
    7: ((6.0, 9.0, 7.5), (11.8, 18.5, 15.0)),
    8: ((9.0, 14.0, 11.5), (14.2, 18.6, 16.4)),
}

SPECTRA = ("pierson-moskowitz", "jonswap")
X_LOW, X_HIGH = 0.2, 5.0  # the band discretised, in omega / omega_0


def spectrum_shape(x: np.ndarray, spectrum: str, gamma: float) -> np.ndarray:
    """s(x) with S(omega) = H_s^2 / omega_0 * s(omega / omega_0) (unnormalised for JONSWAP)."""
    s = 5.0 / 16.0 * x ** -5 * np.exp(-1.25 * x ** -4)
    if spectrum == "jonswap":
        width = np.where(x <= 1.0, 0.07, 0.09)
        s = s * gamma ** np.exp(-((x - 1.0) ** 2) / (2 * width ** 2))
    return s


def quantile_table(spectrum: str, gamma: float, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    """(cumulative energy fraction in [0, 1], x) on [X_LOW, X_HIGH]: x at an energy quantile by
    interpolation (the spectrum's shape depends on x only, so this serves every sea state)."""
    x = np.linspace(X_LOW, X_HIGH, n)
    s = spectrum_shape(x, spectrum, gamma)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(x))])
    return cdf / cdf[-1], x


def _phi(r: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain and phase lag of a unit-static-gain 1-DOF oscillator at frequency ratio r."""
    gain = 1.0 / np.sqrt((1.0 - r * r) ** 2 + (2.0 * zeta * r) ** 2)
    return gain, np.arctan2(2.0 * zeta * r, 1.0 - r * r)


def encounter(omega: np.ndarray, speed_m_s: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """omega_e = omega - k U cos(beta), k = omega^2 / g (deep water)."""
    return omega - omega * omega / GRAVITY_M_S2 * speed_m_s * np.cos(heading_rad)


def heave_pitch_rao(omega: np.ndarray, speed_m_s: np.ndarray, heading_rad: np.ndarray, length_m: float,
                    beam_m: float, draught_m: float) -> tuple[np.ndarray, ...]:
    """Jensen et al. (2004): (heave gain m/m, heave lag rad, pitch gain rad/m, pitch lag rad)."""
    g = GRAVITY_M_S2
    k = omega * omega / g
    we = np.abs(encounter(omega, speed_m_s, heading_rad))
    alpha = np.maximum(we / omega, 1e-6)
    ke = np.abs(k * np.cos(heading_rad))
    sigma = ke * length_m / 2
    kappa = np.exp(-ke * draught_m)
    a = 2.0 * np.sin(k * beam_m * alpha ** 2 / 2) * np.exp(-k * draught_m * alpha ** 2)
    f = np.sqrt((1.0 - k * draught_m) ** 2 + (a * a / (k * beam_m * alpha ** 3)) ** 2)
    small = sigma < 1e-4  # the limits sin(s)/s -> 1, (sin(s)/s - cos(s))/s -> s/3
    s_safe = np.where(small, 1.0, sigma)
    sinc = np.where(small, 1.0, np.sin(s_safe) / s_safe)
    g_term = np.where(small, sigma / 3.0, (np.sin(s_safe) / s_safe - np.cos(s_safe)) / s_safe)
    big_f = kappa * f * sinc
    big_g = kappa * f * (6.0 / length_m) * g_term
    wn = math.sqrt(g / (2.0 * draught_m))
    zeta = a * a / (beam_m * alpha ** 3) * np.sqrt(1.0 / (8.0 * k ** 3 * draught_m))
    gain, lag = _phi(we / wn, zeta)
    return np.abs(big_f) * gain, lag, np.abs(big_g) * gain, lag


def roll_rao(omega: np.ndarray, speed_m_s: np.ndarray, heading_rad: np.ndarray, draught_m: float,
             roll_period_s: float, roll_damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """(roll gain rad/m, roll lag rad): wave slope k |sin beta| e^(-kT) through the roll oscillator."""
    k = omega * omega / GRAVITY_M_S2
    we = np.abs(encounter(omega, speed_m_s, heading_rad))
    gain, lag = _phi(we / (2 * math.pi / roll_period_s), np.full_like(we, roll_damping_ratio))
    return k * np.abs(np.sin(heading_rad)) * np.exp(-k * draught_m) * gain, lag
