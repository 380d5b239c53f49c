"""The deck's frame: where a tilted, rotating platform's top is and how fast its surface moves.

Convention (:class:`landing.PlatformState`): ``position_m`` is the platform origin, the centre
of its base; the platform rotates about it with ``R = quat_to_matrix(quaternion_wxyz)`` (deck
to world); the deck's top is the plane through ``o + R @ [0, 0, top_height_m]`` with normal
``R @ [0, 0, 1]``, bounded by the square ``|x_d|, |y_d| <= size_xy_m / 2`` of the deck frame.
A point ``p`` of the deck moves with ``v_o + omega x (p - o)`` (``omega`` in the world frame).

Every function takes arrays with a leading batch axis (N, ...) and, for a level deck
(``PlatformState.level``), is never needed: callers keep their level code path so that its
numbers stay bit for bit what they were.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .rotation import normalize, quat_to_matrix, rotation_into

__all__ = [
    "deck_matrix",
    "deck_normal",
    "deck_point_velocity",
    "deck_top_point",
    "relative_attitude",
    "to_deck_frame",
    "to_world_frame",
    "vehicle_in_deck_frame",
]


def deck_matrix(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """(..., 3, 3) deck-to-world rotation matrices of (..., 4) w-first quaternions (normalised here)."""
    return quat_to_matrix(normalize(quaternion_wxyz))


def to_deck_frame(R: np.ndarray, origin_m: np.ndarray, point_m: np.ndarray) -> np.ndarray:
    """(..., 3) world points in the deck frame (origin at the platform origin): R^T (p - o)."""
    return np.einsum("...ji,...j->...i", R, np.asarray(point_m, float) - np.asarray(origin_m, float))


def to_world_frame(R: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """(..., 3) deck-frame vectors in the world frame: R v."""
    return np.einsum("...ij,...j->...i", R, vector)


def deck_normal(R: np.ndarray) -> np.ndarray:
    """(..., 3) the deck's upward unit normal in the world frame (R's third column)."""
    return R[..., :, 2]


def deck_point_velocity(velocity_m_s: np.ndarray, omega_rad_s: np.ndarray, origin_m: np.ndarray,
                        point_m: np.ndarray) -> np.ndarray:
    """(..., 3) world velocity of the deck's material point at ``point_m``: v_o + omega x (p - o)."""
    return np.asarray(velocity_m_s, float) + np.cross(omega_rad_s, np.asarray(point_m, float) - origin_m)


def deck_top_point(R: np.ndarray, origin_m: np.ndarray, point_m: np.ndarray, top_height_m: float,
                   half_edge_m: float) -> np.ndarray:
    """(..., 3) the point of the deck's top nearest ``point_m`` (its foot along the normal,
    clipped to the deck square), world frame: where a vehicle over the deck would touch it."""
    local = to_deck_frame(R, origin_m, point_m)
    local[..., 0:2] = np.clip(local[..., 0:2], -half_edge_m, half_edge_m)
    local[..., 2] = top_height_m
    return origin_m + to_world_frame(R, local)


def floor_drop_m(platform, top_height_m: float, half_edge_m: float) -> np.ndarray | None:
    """(N,) how far the deck's lowest top point lies below a level deck's top on the ground
    (>= 0), or None where no deck does (every level deck at ground height: callers keep their
    numbers). The fly zone's floor (the minimum altitude) moves down by it, so that a vehicle
    meeting a deck in its heave trough or on its low side is not ended as too low."""
    z = np.asarray(platform.position_m, dtype=float)[:, 2]
    if platform.quaternion_wxyz is None:
        if not (z < 0.0).any():
            return None
        return np.maximum(0.0, -z)
    R = deck_matrix(platform.quaternion_wxyz)
    corners = np.array([[sx * half_edge_m, sy * half_edge_m, top_height_m] for sx in (-1, 1) for sy in (-1, 1)])
    lowest = z + np.min(np.einsum("nij,kj->nki", R, corners)[..., 2], axis=1)
    drop = np.maximum(0.0, top_height_m - lowest)
    return drop if drop.any() else None


def relative_attitude(deck_wxyz: np.ndarray, body_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) the body's attitude relative to the deck, q_deck^-1 * q_body (w first; unit inputs)."""
    a = np.asarray(deck_wxyz, float)
    b = np.asarray(body_wxyz, float)
    w1, x1, y1, z1 = a[..., 0], -a[..., 1], -a[..., 2], -a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def vehicle_in_deck_frame(platform, position_m: np.ndarray, quaternion_wxyz: np.ndarray, velocity_m_s: np.ndarray,
                          top_height_m: float, half_edge_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A vehicle seen from a tilted, moving deck (a :class:`landing.PlatformState`, rows of N):
    its position relative to the platform origin, its attitude relative to the deck and the
    relative velocity *deck minus vehicle*, all in the deck's frame (z along the deck's normal).

    The deck's velocity is its material point's under the vehicle (the foot of the vehicle's
    centre on the deck top, :func:`deck_top_point`): ``v_o + omega x r``, what the vehicle meets
    at contact. In this frame a tilted deck is a level deck at the origin, so every level-deck
    formula (touchdown test, contact outcomes) applies unchanged. (One compiled pass: the
    sensing tick calls it for every environment.)
    """
    f = np.ascontiguousarray
    pos = f(position_m, dtype=float)
    n = pos.shape[0]
    out = (np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)))
    _in_deck_kernel(pos, f(quaternion_wxyz, dtype=float), f(velocity_m_s, dtype=float),
                    f(platform.position_m, dtype=float), f(platform.velocity_m_s, dtype=float),
                    f(platform.attitude_wxyz(), dtype=float), f(platform.angular_velocity(), dtype=float),
                    float(top_height_m), float(half_edge_m), *out)
    return out


@numba.njit(cache=True)
def _in_deck_kernel(pos, quat, vel, origin, v_o, q_deck, w_deck, top_z, half_edge, out_pos, out_quat, out_rel_v):
    R = np.empty((3, 3))
    for i in range(pos.shape[0]):
        w, x, y, z = q_deck[i, 0], q_deck[i, 1], q_deck[i, 2], q_deck[i, 3]
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        rotation_into(w, x, y, z, R)
        ex, ey, ez = pos[i, 0] - origin[i, 0], pos[i, 1] - origin[i, 1], pos[i, 2] - origin[i, 2]
        lx = R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez
        ly = R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez
        lz = R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez
        out_pos[i, 0], out_pos[i, 1], out_pos[i, 2] = lx, ly, lz
        # q_deck^-1 * q_body
        a, b, c, d = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        out_quat[i, 0] = w * a + x * b + y * c + z * d
        out_quat[i, 1] = w * b - x * a - y * d + z * c
        out_quat[i, 2] = w * c + x * d - y * a - z * b
        out_quat[i, 3] = w * d - x * c + y * b - z * a
        # the deck's material point under the vehicle: its foot on the top, clipped to the square
        fx, fy = min(max(lx, -half_edge), half_edge), min(max(ly, -half_edge), half_edge)
        rx = R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * top_z
        ry = R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * top_z
        rz = R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * top_z
        dvx = v_o[i, 0] + w_deck[i, 1] * rz - w_deck[i, 2] * ry - vel[i, 0]
        dvy = v_o[i, 1] + w_deck[i, 2] * rx - w_deck[i, 0] * rz - vel[i, 1]
        dvz = v_o[i, 2] + w_deck[i, 0] * ry - w_deck[i, 1] * rx - vel[i, 2]
        out_rel_v[i, 0] = R[0, 0] * dvx + R[1, 0] * dvy + R[2, 0] * dvz
        out_rel_v[i, 1] = R[0, 1] * dvx + R[1, 1] * dvy + R[2, 1] * dvz
        out_rel_v[i, 2] = R[0, 2] * dvx + R[1, 2] * dvy + R[2, 2] * dvz


@numba.njit(cache=True)
def pose_deck_geoms(rows, quat, omega, origin, velocity, vehicle_pos, geom_quat, geom_pos, site_quat, site_pos,
                    geom_ids, site_ids, centre, top_z, half_edge, platform_qvel):
    """Turn platform geoms about their bodies' origins for an engine whose platform body only
    slides (MuJoCo's, both for its ``step`` and for the fused loop, so both give the same numbers).

    For each row i of ``rows``: the geom ``geom_ids[i]`` and site ``site_ids[i]`` get the deck's
    rotation ``quat[i]`` (normalised here) and the position ``R centre[i]`` in the body frame; the
    platform's sliding velocity ``platform_qvel[i]`` becomes the velocity of the deck's material
    point under ``vehicle_pos[i]`` (its foot on the deck top, clipped to the square):
    ``velocity[i] + omega[i] x r`` (``omega`` world frame, r from the origin ``origin[i]``).
    """
    R = np.empty((3, 3))
    for i in rows:
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        rotation_into(w, x, y, z, R)
        g, s = geom_ids[i], site_ids[i]
        geom_quat[g, 0], geom_quat[g, 1], geom_quat[g, 2], geom_quat[g, 3] = w, x, y, z
        site_quat[s, 0], site_quat[s, 1], site_quat[s, 2], site_quat[s, 3] = w, x, y, z
        for j in range(3):
            c = R[j, 0] * centre[i, 0] + R[j, 1] * centre[i, 1] + R[j, 2] * centre[i, 2]
            geom_pos[g, j] = c
            site_pos[s, j] = c
        ex = vehicle_pos[i, 0] - origin[i, 0]
        ey = vehicle_pos[i, 1] - origin[i, 1]
        ez = vehicle_pos[i, 2] - origin[i, 2]
        lx = min(max(R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez, -half_edge), half_edge)
        ly = min(max(R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez, -half_edge), half_edge)
        rx = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * top_z
        ry = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * top_z
        rz = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * top_z
        platform_qvel[i, 0] = velocity[i, 0] + omega[i, 1] * rz - omega[i, 2] * ry
        platform_qvel[i, 1] = velocity[i, 1] + omega[i, 2] * rx - omega[i, 0] * rz
        platform_qvel[i, 2] = velocity[i, 2] + omega[i, 0] * ry - omega[i, 1] * rx
