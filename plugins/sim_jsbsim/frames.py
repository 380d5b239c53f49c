"""Units and frames at the JSBSim boundary: imperial <-> SI, structural frame, JSBSim Euler, geodetic <-> ENU.

JSBSim works in feet, pounds-force, slugs and the aerospace frames (world NED, body FRD,
structural frame x aft / y right / z up in inches); the project works in SI, world ENU and
body FLU. Every value crossing the boundary goes through one function: the generic
NED/FRD <-> ENU/FLU vector and quaternion maps are :mod:`landing.frames`' (imported from
there, never copied); what is JSBSim's alone, its units, its structural frame, its Euler
angles and the spherical planet about the origin, is here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from landing.frames import quat_to_euler_zyx

__all__ = [
    "FT_M", "IN_M", "LBF_N", "SLUG_KG", "SLUG_FT2_KG_M2", "LBF_FT_N_M", "STANDARD_G_FT_S2",
    "m_to_ft", "ft_to_m", "n_to_lbf", "lbf_to_n", "kg_to_slug", "slug_to_kg",
    "kg_m2_to_slug_ft2", "slug_ft2_to_kg_m2", "n_m_to_lbf_ft", "lbf_ft_to_n_m",
    "flu_to_structural_in", "quat_enu_flu_from_ned_euler", "ned_euler_from_quat_enu_flu",
    "LocalTangentPlane",
]

# Exact by definition (international foot and pound, 1959).
FT_M = 0.3048
IN_M = 0.0254
LBF_N = 4.4482216152605
# A slug is the mass that 1 lbf accelerates at 1 ft/s^2.
SLUG_KG = LBF_N / FT_M
SLUG_FT2_KG_M2 = SLUG_KG * FT_M**2
LBF_FT_N_M = LBF_N * FT_M
# JSBSim's weight <-> mass constant (FGJSBBase::slugtolb): emptywt [lbs] = mass [slug] * this.
STANDARD_G_FT_S2 = 32.174049


def m_to_ft(x):
    return np.asarray(x, dtype=float) / FT_M


def ft_to_m(x):
    return np.asarray(x, dtype=float) * FT_M


def n_to_lbf(x):
    return np.asarray(x, dtype=float) / LBF_N


def lbf_to_n(x):
    return np.asarray(x, dtype=float) * LBF_N


def kg_to_slug(x):
    return np.asarray(x, dtype=float) / SLUG_KG


def slug_to_kg(x):
    return np.asarray(x, dtype=float) * SLUG_KG


def kg_m2_to_slug_ft2(x):
    return np.asarray(x, dtype=float) / SLUG_FT2_KG_M2


def slug_ft2_to_kg_m2(x):
    return np.asarray(x, dtype=float) * SLUG_FT2_KG_M2


def n_m_to_lbf_ft(x):
    return np.asarray(x, dtype=float) / LBF_FT_N_M


def lbf_ft_to_n_m(x):
    return np.asarray(x, dtype=float) * LBF_FT_N_M


# ----------------------------------------------------------------------------- axes

_FLU_STRUCTURAL_SIGN = np.array([-1.0, -1.0, 1.0])


def flu_to_structural_in(p_m: np.ndarray) -> np.ndarray:
    """(..., 3) body FLU position in metres -> JSBSim structural frame (x aft, y right, z up), inches.

    Valid for a model whose CG sits at the structural origin, as the generated model's does.
    """
    return np.asarray(p_m, dtype=float) * _FLU_STRUCTURAL_SIGN / IN_M


# ----------------------------------------------------------------------------- attitude

# JSBSim's (phi, theta, psi) are the aerospace ZYX angles of the body-FRD-to-NED rotation,
# R_ned_frd = Rz(psi) Ry(theta) Rx(phi), psi in [0, 2 pi). The map to the project's attitude
# is landing.frames.quat_ned_frd_to_enu_flu; R_enu_flu = P R_ned_frd F with P the NED<->ENU
# swap and F the FRD<->FLU flip.
#
# P Rz(psi) Ry(theta) Rx(phi) F = Rz(pi/2 - psi) Ry(-theta) Rx(phi), because P = Rz(pi/2) Rx(pi)
# and a half turn about x flips the sign of the following y and z rotations. So JSBSim's
# Euler angles map to the ENU/FLU ones without a quaternion product; these turn them into
# the ENU half angles (roll, pitch, yaw) / 2.
_HALF_SIGN = np.array([0.5, -0.5, -0.5])
_HALF_OFFSET = np.array([0.0, 0.0, np.pi / 4])


def quat_enu_flu_from_ned_euler(phi, theta, psi) -> np.ndarray:
    """JSBSim Euler angles (NED/FRD, rad, shape (N,)) -> (N, 4) body-FLU-to-ENU quaternions.

    The fast path of ``landing.frames.quat_ned_frd_to_enu_flu(landing.rotation.quat_from_euler(
    phi, theta, psi))`` (up to sign), written out because it runs at every physics step.
    """
    half = np.column_stack([phi, theta, psi]) * _HALF_SIGN + _HALF_OFFSET
    (cr, cp, cy), (sr, sp, sy) = np.cos(half).T, np.sin(half).T
    crcp, srcp, crsp, srsp = cr * cp, sr * cp, cr * sp, sr * sp
    q = np.empty((half.shape[0], 4))
    q[:, 0] = crcp * cy + srsp * sy
    q[:, 1] = srcp * cy - crsp * sy
    q[:, 2] = crsp * cy + srcp * sy
    q[:, 3] = crcp * sy - srsp * cy
    return q


def ned_euler_from_quat_enu_flu(q_enu_flu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 4) body-FLU-to-ENU quaternions -> JSBSim's (phi, theta, psi), NED/FRD, rad, psi in [0, 2 pi)."""
    roll, pitch, yaw = quat_to_euler_zyx(q_enu_flu)
    return roll, -pitch, np.mod(np.pi / 2 - yaw, 2 * np.pi)


# ----------------------------------------------------------------------------- position


@dataclass(frozen=True)
class LocalTangentPlane:
    """East-north-up metres about a geodetic origin on a spherical planet of radius ``radius_m``.

    The simulator gives JSBSim a spherical planet, so geodetic and geocentric latitude
    coincide and these conversions are exact (through Earth-centred Cartesian coordinates);
    the ENU z of a point 10 m away differs from its altitude gain by d^2 / 2R ~ 1e-5 m. The
    one approximation the simulator makes on top is to use JSBSim's vehicle-local NED (for
    velocity and attitude) as the origin's: the two differ by d / R ~ 2e-6 rad at 10 m.

    Attributes:
        latitude_rad, longitude_rad: origin, radians.
        altitude_m: origin height above the planet's sea level (ENU z = 0 there).
        radius_m: sea-level radius of the planet.
    """

    latitude_rad: float
    longitude_rad: float
    altitude_m: float
    radius_m: float

    def __post_init__(self) -> None:
        # Rows: east, north, up unit vectors in Earth-centred Cartesian coordinates.
        sl, cl = np.sin(self.latitude_rad), np.cos(self.latitude_rad)
        so, co = np.sin(self.longitude_rad), np.cos(self.longitude_rad)
        basis = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
        object.__setattr__(self, "_basis", basis)
        object.__setattr__(self, "_origin", self._ecef(self.latitude_rad, self.longitude_rad,
                                                       self.altitude_m))

    def _ecef(self, lat, lon, alt) -> np.ndarray:
        r = self.radius_m + np.asarray(alt, dtype=float)
        lat, lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
        cos_lat = np.cos(lat)
        return np.stack([r * cos_lat * np.cos(lon), r * cos_lat * np.sin(lon), r * np.sin(lat)], axis=-1)

    def ecef_to_enu(self, ecef_m: np.ndarray) -> np.ndarray:
        """(..., 3) planet-centred, planet-fixed Cartesian metres -> (..., 3) ENU metres."""
        return (np.asarray(ecef_m, dtype=float) - self._origin) @ self._basis.T

    def to_enu(self, latitude_rad, longitude_rad, altitude_m) -> np.ndarray:
        """Geodetic (radians, radians, metres above sea level) of shape (...) -> (..., 3) ENU metres."""
        return (self._ecef(latitude_rad, longitude_rad, altitude_m) - self._origin) @ self._basis.T

    def from_enu(self, enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(..., 3) ENU metres -> (latitude_rad, longitude_rad, altitude_m), each of shape (...)."""
        p = self._origin + np.asarray(enu_m, dtype=float) @ self._basis
        r = np.linalg.norm(p, axis=-1)
        return (np.arcsin(p[..., 2] / r), np.arctan2(p[..., 1], p[..., 0]), r - self.radius_m)
