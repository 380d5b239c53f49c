"""Every converter of landing.frames: known values, round trips, agreement with rotation matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from landing import frames as fr
from landing.rotation import quat_to_matrix, rotate

E = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU -> NED
F = np.diag([1.0, -1.0, -1.0])  # FLU -> FRD

angles = st.floats(-3.0, 3.0, allow_nan=False)
small = st.floats(-1.2, 1.2, allow_nan=False)  # away from the Euler singularities
vec = st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3)


def _quat(seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=4)
    return q / np.linalg.norm(q)


def same_rotation(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.abs(quat_to_matrix(a) - quat_to_matrix(b)).max() < tol)


def test_world_vectors_known_values():
    np.testing.assert_allclose(fr.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(fr.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(fr.enu_to_ned([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), [[0, 1, 0], [0, 0, -1]])


def test_body_vectors_known_values():
    np.testing.assert_allclose(fr.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    np.testing.assert_allclose(fr.frd_to_flu([1.0, -2.0, -3.0]), [1.0, 2.0, 3.0])
    # a left turn (yaw rate +z in FLU) is a negative yaw rate in FRD
    assert fr.flu_to_frd([0.0, 0.0, 0.5])[2] == -0.5


@given(vec)
def test_vector_round_trips(v):
    np.testing.assert_allclose(fr.ned_to_enu(fr.enu_to_ned(v)), v)
    np.testing.assert_allclose(fr.frd_to_flu(fr.flu_to_frd(v)), v)
    np.testing.assert_allclose(fr.enu_to_ned(v), E @ np.asarray(v))
    np.testing.assert_allclose(fr.flu_to_frd(v), F @ np.asarray(v))


def test_attitude_known_values():
    # level, nose east (ENU identity) is level with heading 90 deg in NED
    q = fr.quat_enu_flu_to_ned_frd([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(q, [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)], atol=1e-12)
    roll, pitch, yaw = fr.quat_to_euler_zyx(q)
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and yaw == pytest.approx(math.pi / 2)
    # nose north in ENU (yaw +90 deg) is heading 0 in NED: the identity
    q_north = fr.rotors_to_quat(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(fr.quat_enu_flu_to_ned_frd(q_north), [1.0, 0.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_attitude_conversion_is_the_frame_change(seed):
    q = _quat(seed)
    q_ned = fr.quat_enu_flu_to_ned_frd(q)
    np.testing.assert_allclose(quat_to_matrix(q_ned), E @ quat_to_matrix(q) @ F, atol=1e-12)
    assert same_rotation(fr.quat_ned_frd_to_enu_flu(q_ned), q)
    # a body vector mapped to the world agrees in both conventions
    b = np.array([0.3, -1.2, 0.7])
    np.testing.assert_allclose(fr.enu_to_ned(rotate(q, b)), rotate(q_ned, fr.flu_to_frd(b)), atol=1e-12)


def test_quat_multiply_known_values():
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_allclose(fr.quat_multiply(i, j), k)
    np.testing.assert_allclose(fr.quat_multiply(j, i), -k)
    np.testing.assert_allclose(fr.quat_multiply([1, 0, 0, 0], _quat(3)), _quat(3))


@given(angles)
def test_yaw_round_trip_and_known_values(yaw):
    assert float(fr.yaw_enu_to_ned(0.0)) == pytest.approx(math.pi / 2)  # east
    assert float(fr.yaw_enu_to_ned(math.pi / 2)) == pytest.approx(0.0)  # north
    back = float(fr.yaw_ned_to_enu(fr.yaw_enu_to_ned(yaw)))
    assert abs(float(fr.wrap_pi(back - yaw))) < 1e-9
    # the converted heading is the NED yaw of the converted attitude
    q_ned = fr.quat_enu_flu_to_ned_frd(fr.rotors_to_quat(0.0, 0.0, yaw))
    assert abs(float(fr.wrap_pi(fr.quat_to_euler_zyx(q_ned)[2] - fr.yaw_enu_to_ned(yaw)))) < 1e-9


@given(small, small, angles)
@settings(max_examples=200)
def test_euler_zyx_round_trip(roll, pitch, yaw):
    q = fr.euler_zyx_to_quat(roll, pitch, yaw)
    r2, p2, y2 = fr.quat_to_euler_zyx(q)
    assert (r2, p2) == (pytest.approx(roll, abs=1e-9), pytest.approx(pitch, abs=1e-9))
    assert abs(float(fr.wrap_pi(y2 - yaw))) < 1e-9
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    np.testing.assert_allclose(quat_to_matrix(q), rz @ ry @ rx, atol=1e-12)


@given(small, small, angles)
@settings(max_examples=200)
def test_rotors_round_trip_and_convention(roll, pitch, yaw):
    q = fr.rotors_to_quat(roll, pitch, yaw)
    r2, p2, y2 = fr.quat_to_rotors(q)
    assert (r2, p2) == (pytest.approx(roll, abs=1e-9), pytest.approx(pitch, abs=1e-9))
    assert abs(float(fr.wrap_pi(y2 - yaw))) < 1e-9
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    np.testing.assert_allclose(quat_to_matrix(q), rz @ rx @ ry, atol=1e-12)  # R = Rz(yaw) Rx(roll) Ry(pitch)


def test_rotors_signs_match_the_method():
    # METHOD.md: positive pitch tilts thrust toward +x_s, positive roll toward -y_s
    thrust_dir = rotate(fr.rotors_to_quat(0.0, 0.2, 0.0), np.array([0.0, 0.0, 1.0]))
    assert thrust_dir[0] > 0.19
    thrust_dir = rotate(fr.rotors_to_quat(0.2, 0.0, 0.0), np.array([0.0, 0.0, 1.0]))
    assert thrust_dir[1] < -0.19


def test_setpoint_attitude_through_mavlink_and_back():
    """The path of a set-point: RotorS angles at the current yaw -> NED/FRD quaternion (deploy)
    -> ENU/FLU -> RotorS angles (the SITL) gives back roll and pitch."""
    for roll, pitch, yaw in [(0.1, -0.2, 0.0), (-0.37, 0.3, 2.5), (0.0, 0.37, -1.9)]:
        q_ned = fr.quat_enu_flu_to_ned_frd(fr.rotors_to_quat(roll, pitch, yaw))
        r2, p2, y2 = fr.quat_to_rotors(fr.quat_ned_frd_to_enu_flu(q_ned))
        assert (float(r2), float(p2)) == (pytest.approx(roll), pytest.approx(pitch))
        assert abs(float(fr.wrap_pi(y2 - yaw))) < 1e-12


def test_batches_broadcast():
    q = np.stack([_quat(s) for s in range(5)])
    out = fr.quat_enu_flu_to_ned_frd(q)
    assert out.shape == (5, 4)
    for row, qi in zip(out, q):
        assert same_rotation(row, fr.quat_enu_flu_to_ned_frd(qi))
    r, p, y = fr.quat_to_rotors(q)
    assert r.shape == p.shape == y.shape == (5,)
    assert fr.enu_to_ned(np.zeros((2, 7, 3))).shape == (2, 7, 3)


def test_wrap_pi():
    np.testing.assert_allclose(fr.wrap_pi([0.0, math.pi, -math.pi, 3 * math.pi, 7.0]),
                               [0.0, -math.pi, -math.pi, -math.pi, 7.0 - 2 * math.pi])
