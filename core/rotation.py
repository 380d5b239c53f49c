"""Vectorised rotations. Quaternions are (w, x, y, z), rotating body vectors into the world."""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "rotation_into",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_from_euler",
    "yaw_of",
    "rotate",
    "rotate_inverse",
    "rot_z",
    "xyzw_to_wxyz",
    "wxyz_to_xyzw",
    "normalize",
]


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) w-first unit quaternions -> (..., 3, 3) rotation matrices (body to world)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) w-first quaternions with w >= 0."""
    r = np.asarray(r, dtype=float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    qw = np.sqrt(np.maximum(0.0, 1 + m00 + m11 + m22)) / 2
    qx = np.sqrt(np.maximum(0.0, 1 + m00 - m11 - m22)) / 2
    qy = np.sqrt(np.maximum(0.0, 1 - m00 + m11 - m22)) / 2
    qz = np.sqrt(np.maximum(0.0, 1 - m00 - m11 + m22)) / 2
    qx = np.copysign(qx, r[..., 2, 1] - r[..., 1, 2])
    qy = np.copysign(qy, r[..., 0, 2] - r[..., 2, 0])
    qz = np.copysign(qz, r[..., 1, 0] - r[..., 0, 1])
    return normalize(np.stack([qw, qx, qy, qz], axis=-1))


def quat_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll)) -> (..., 4) w-first quaternions."""
    cr, sr = np.cos(np.asarray(roll) / 2), np.sin(np.asarray(roll) / 2)
    cp, sp = np.cos(np.asarray(pitch) / 2), np.sin(np.asarray(pitch) / 2)
    cy, sy = np.cos(np.asarray(yaw) / 2), np.sin(np.asarray(yaw) / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Yaw (rad) of w-first quaternions: heading of the body x axis in the world."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate body-frame vectors (..., 3) into the world frame."""
    return np.einsum("...ij,...j->...i", quat_to_matrix(q), v)


def rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate world-frame vectors (..., 3) into the body frame."""
    return np.einsum("...ji,...j->...i", quat_to_matrix(q), v)


def rot_z(yaw: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation about z."""
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """PyBullet / ROS order (x, y, z, w) -> project order (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Project order (w, x, y, z) -> PyBullet / ROS order (x, y, z, w)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


@numba.njit(cache=True, inline="always")
def rotation_into(w: float, x: float, y: float, z: float, R: np.ndarray) -> None:
    """Compiled kernels' quaternion -> rotation matrix (body to world), written into R (3, 3)."""
    R[0, 0] = 1 - 2 * (y * y + z * z); R[0, 1] = 2 * (x * y - w * z); R[0, 2] = 2 * (x * z + w * y)  # noqa: E702
    R[1, 0] = 2 * (x * y + w * z); R[1, 1] = 1 - 2 * (x * x + z * z); R[1, 2] = 2 * (y * z - w * x)  # noqa: E702
    R[2, 0] = 2 * (x * z - w * y); R[2, 1] = 2 * (y * z + w * x); R[2, 2] = 1 - 2 * (x * x + y * y)  # noqa: E702
