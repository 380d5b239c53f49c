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

import numpy as np

from .rotation import quat_to_matrix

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
    q = np.asarray(quaternion_wxyz, dtype=float)
    return quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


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
    formula (touchdown test, contact outcomes) applies unchanged.
    """
    q = np.asarray(platform.attitude_wxyz(), float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    R = quat_to_matrix(q)
    o = np.asarray(platform.position_m, float)
    pos_d = to_deck_frame(R, o, position_m)
    quat_d = relative_attitude(q, quaternion_wxyz)
    foot = deck_top_point(R, o, position_m, top_height_m, half_edge_m)
    v_deck = deck_point_velocity(platform.velocity_m_s, platform.angular_velocity(), o, foot)
    rel_v_d = np.einsum("...ji,...j->...i", R, v_deck - np.asarray(velocity_m_s, float))
    return pos_d, quat_d, rel_v_d
