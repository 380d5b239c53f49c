"""The in-tree airframes: registered with summaries, valid bodies, hover-feasible, and converted
correctly from their sources (rpm vs rad/s, asymmetric arms, rotor directions)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import landing
from landing.flight import allocation_matrix
from landing.registry import build_registry
from landing.plugins.vehicle_basic import CRAZYFLIE2, IRIS, PRESETS

G = 9.81
#: control headroom asked of every preset: hover needs at most 80 % of the maximum rotor speed
#: (thrust-to-weight >= 1 / 0.8^2 = 1.56), so attitude and climb commands do not saturate at hover.
MAX_HOVER_SPEED_FRACTION = 0.8



@pytest.fixture(scope="module")
def registry():
    return build_registry()


def test_registers_every_preset_with_a_summary(registry):
    names = set(registry.names("vehicle"))
    assert {"hummingbird", "iris", "crazyflie2"} <= names
    for name in PRESETS:
        comp = registry.get("vehicle", name)
        assert comp.summary.strip(), f"vehicle {name} has no summary"
        built = registry.build("vehicle", name, None)
        assert isinstance(built, landing.VehicleParams)
        assert built == PRESETS[name][0]


def test_hummingbird_is_todays_default():
    assert PRESETS["hummingbird"][0] == landing.VehicleParams() == landing.HUMMINGBIRD


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_hovers_with_margin(name):
    v = PRESETS[name][0]
    n = len(v.rotor_angles_rad)
    weight_n = v.mass_kg * G
    max_thrust_n = n * v.rotor_force_constant_n_s2 * v.max_rotor_speed_rad_s ** 2
    hover_speed = math.sqrt(weight_n / (n * v.rotor_force_constant_n_s2))
    print(f"{name}: mass {v.mass_kg:.4g} kg, T/W {max_thrust_n / weight_n:.2f}, "
          f"hover {hover_speed:.0f} of {v.max_rotor_speed_rad_s:.0f} rad/s")
    assert n * v.rotor_force_constant_n_s2 * hover_speed ** 2 == pytest.approx(weight_n)
    assert hover_speed <= MAX_HOVER_SPEED_FRACTION * v.max_rotor_speed_rad_s
    assert max_thrust_n > weight_n / MAX_HOVER_SPEED_FRACTION ** 2


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_geometry_is_a_flyable_quad(name):
    """Opposite rotors spin the same way, neighbours opposite ways; the allocation is full rank
    (roll, pitch, yaw, thrust all controllable); the rotor discs do not overlap."""
    v = PRESETS[name][0]
    a = np.asarray(v.rotor_angles_rad)
    d = np.asarray(v.rotor_directions)
    assert len(a) == len(d) == 4 and sum(d) == 0
    for i in range(4):
        opposite = int(np.argmin(np.abs(np.angle(np.exp(1j * (a - a[i] - np.pi))))))
        assert d[opposite] == d[i], f"{name}: rotors {i} and {opposite} face each other but spin oppositely"
    assert np.linalg.matrix_rank(allocation_matrix(v)) == 4
    pos = v.rotor_positions_body_m[:, :2]
    gaps = [np.linalg.norm(pos[i] - pos[j]) for i in range(4) for j in range(i + 1, 4)]
    assert min(gaps) > 2 * v.rotor_radius_m, f"{name}: rotor discs overlap"


def test_iris_keeps_the_real_frames_lever_arms():
    """PX4 iris rotor poses (x, y) 0.13/-0.22, -0.13/0.20, 0.13/0.22, -0.13/-0.20 m: one averaged
    arm must give the same summed roll (|y|) and pitch (|x|) lever arms as the real frame."""
    real = np.array([[0.13, -0.22], [-0.13, 0.20], [0.13, 0.22], [-0.13, -0.20]])
    pos = IRIS.rotor_positions_body_m[:, :2]
    np.testing.assert_allclose(np.abs(pos).sum(axis=0), np.abs(real).sum(axis=0), rtol=1e-12)
    # each preset rotor is in the same quadrant as PX4's rotor of that index
    np.testing.assert_array_equal(np.sign(pos), np.sign(real))
    assert IRIS.mass_kg == pytest.approx(1.55)
    # PX4 turningDirection: rotor_0, rotor_1 ccw; rotor_2, rotor_3 cw
    assert IRIS.rotor_directions == (1, 1, -1, -1)


def test_crazyflie_constants_are_converted_from_rpm():
    """gym-pybullet-drones: thrust = 3.16e-10 rpm^2, torque = 7.94e-12 rpm^2, and the maximum
    is the rpm at which 4 rotors lift 2.25 x its weight (G = 9.8)."""
    rpm = 15000.0
    w = rpm * 2 * math.pi / 60
    thrust = CRAZYFLIE2.rotor_force_constant_n_s2 * w ** 2
    assert thrust == pytest.approx(3.16e-10 * rpm ** 2, rel=1e-12)
    assert CRAZYFLIE2.rotor_moment_constant_m * thrust == pytest.approx(7.94e-12 * rpm ** 2, rel=1e-12)
    max_thrust = 4 * CRAZYFLIE2.rotor_force_constant_n_s2 * CRAZYFLIE2.max_rotor_speed_rad_s ** 2
    assert max_thrust == pytest.approx(2.25 * 0.027 * 9.8, rel=1e-12)
    assert CRAZYFLIE2.max_rotor_speed_rad_s == pytest.approx(2272.7, abs=0.1)  # 21703 rpm
    # cf2x props at (+-0.028, +-0.028) m: arm 0.0396 m, the urdf says 0.0397
    assert np.abs(CRAZYFLIE2.rotor_positions_body_m[:, :2]).max() == pytest.approx(0.028, abs=1e-4)
    # BaseAviary z torque = -t0 + t1 - t2 + t3 and the core's yaw torque is -direction * k_m * thrust
    yaw_row = allocation_matrix(CRAZYFLIE2)[2]
    np.testing.assert_array_equal(np.sign(yaw_row), [-1, 1, -1, 1])


def test_presets_span_three_sizes():
    masses = sorted(PRESETS[n][0].mass_kg for n in PRESETS)
    assert masses[0] < 0.05 and 0.5 < masses[1] < 1.0 and 1.4 < masses[2] < 2.0

