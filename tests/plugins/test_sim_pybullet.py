"""The PyBullet backend: frames at the boundary, rigid-body dynamics, the carrying platform, batching."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import landing
from landing import BodyWrench, ConfigError, PlatformGeometry, PlatformState, VehicleState
from landing.registry import build_registry
from landing.rotation import quat_from_euler, quat_to_matrix, wxyz_to_xyzw, xyzw_to_wxyz

pybullet = pytest.importorskip("pybullet")

from landing.plugins.sim_pybullet import PybulletConfig  # noqa: E402

DT = 0.002
G = 9.8
VEHICLE = landing.HUMMINGBIRD
PLATFORM = PlatformGeometry()
MASS = VEHICLE.mass_kg
INERTIA = np.asarray(VEHICLE.inertia_kg_m2)
# Body origin of a vehicle standing on the platform top.
RESTING_Z = PLATFORM.top_height_m + VEHICLE.collision_bottom_m


@pytest.fixture
def make_sim():
    """Build simulators through a fresh registry; close them all after the test."""
    built = []

    def make(n_envs=1, config=None, **context):
        context = {"vehicle": VEHICLE, "platform": PLATFORM, "timestep_s": DT,
                   "gravity_m_s2": G, "seed": 0, **context}
        sim = build_registry().build("simulator", "pybullet", config, n_envs=n_envs, **context)
        built.append(sim)
        return sim

    yield make
    for sim in built:
        sim.close()


def wrench(n, force_body_n=(0.0, 0.0, 0.0), torque_body_nm=(0.0, 0.0, 0.0)):
    """A consistent wrench: the force shared by the four rotors, the rest of the torque pure."""
    force = np.broadcast_to(np.asarray(force_body_n, dtype=float), (n, 3)).copy()
    torque = np.broadcast_to(np.asarray(torque_body_nm, dtype=float), (n, 3)).copy()
    rotor_forces = np.repeat(force[:, None, :] / 4, 4, axis=1)
    arm_moments = np.cross(VEHICLE.rotor_positions_body_m[None], rotor_forces).sum(axis=1)
    return BodyWrench(rotor_forces, torque - arm_moments, force, torque)


def platform_at(n, position_m=(0.0, 0.0, 0.0), velocity_m_s=(0.0, 0.0, 0.0)):
    return PlatformState(np.broadcast_to(np.asarray(position_m, float), (n, 3)).copy(),
                         np.broadcast_to(np.asarray(velocity_m_s, float), (n, 3)).copy(),
                         np.zeros((n, 3)))


def place(sim, position_m, yaw_rad=0.0, quaternion_wxyz=None, velocity_m_s=None, platform=None):
    n = sim.n_envs
    state = VehicleState.at_rest(np.broadcast_to(np.asarray(position_m, float), (n, 3)), yaw_rad)
    if quaternion_wxyz is not None:
        state.quaternion_wxyz[:] = quaternion_wxyz
    if velocity_m_s is not None:
        state.velocity_m_s[:] = velocity_m_s
    sim.reset(np.ones(n, dtype=bool), state, platform or platform_at(n))


def run(sim, steps, w=None, platform=None):
    w = w if w is not None else wrench(sim.n_envs)
    platform = platform or platform_at(sim.n_envs)
    for _ in range(steps):
        sim.step(w, platform)
    return sim.vehicle_state()


# ------------------------------------------------------------------ boundary and contract


def test_quaternion_converter_round_trips_and_matches_pybullet():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_array_equal(xyzw_to_wxyz(wxyz_to_xyzw(q)), q)
    # A known rotation: yaw 90 deg maps body x to world y; PyBullet returns it as (x, y, z, w).
    q_pb = pybullet.getQuaternionFromEuler([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(xyzw_to_wxyz(q_pb), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(xyzw_to_wxyz(q_pb)) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    for qi in q[:10]:
        m_pb = np.reshape(pybullet.getMatrixFromQuaternion(wxyz_to_xyzw(qi)), (3, 3))
        np.testing.assert_allclose(m_pb, quat_to_matrix(qi), atol=1e-12)


def test_satisfies_protocol_and_reads_back_a_reset_state(make_sim):
    sim = make_sim(n_envs=2)
    assert isinstance(sim, landing.Simulator)
    assert sim.n_envs == 2 and sim.timestep_s == DT and "contact" in sim.features
    q = quat_from_euler(np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([1.0, -2.5]))
    state = VehicleState(np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 2.0]]), q,
                         np.array([[0.1, -0.2, 0.3], [0.0, 1.0, 0.0]]),
                         np.array([[0.5, -1.0, 2.0], [1.5, 0.0, -0.5]]))
    sim.reset(np.ones(2, dtype=bool), state, platform_at(2))
    got = sim.vehicle_state()
    np.testing.assert_allclose(got.position_m, state.position_m, atol=1e-12)
    signs = np.sign(np.sum(got.quaternion_wxyz * q, axis=1, keepdims=True))
    np.testing.assert_allclose(got.quaternion_wxyz * signs, q, atol=1e-12)
    np.testing.assert_allclose(got.velocity_m_s, state.velocity_m_s, atol=1e-12)
    # Body-frame angular velocity in and out (PyBullet keeps it in the world frame).
    np.testing.assert_allclose(got.angular_velocity_rad_s, state.angular_velocity_rad_s, atol=1e-12)


def test_bad_arguments_raise_config_error(make_sim):
    for n_envs in (0, -3, 1.5):
        with pytest.raises(ConfigError, match="n_envs"):
            make_sim(n_envs=n_envs)
    for timestep_s in (0.0, -0.002, float("nan")):
        with pytest.raises(ConfigError, match="timestep_s"):
            make_sim(timestep_s=timestep_s)
    with pytest.raises(ConfigError, match="gravity_m_s2"):
        make_sim(gravity_m_s2=-9.8)


@pytest.mark.parametrize("field, value", [("solver_iterations", 0), ("solver_iterations", 2.5),
                                          ("friction_coefficient", -0.1), ("restitution", 1.5),
                                          ("env_spacing_m", 0.0)])
def test_bad_config_fields_raise_config_error_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        PybulletConfig(**{field: value})


def test_missing_pybullet_is_a_missing_dependency_error(monkeypatch):
    from landing.plugins.sim_pybullet import make_simulator

    monkeypatch.setitem(sys.modules, "pybullet", None)  # makes `import pybullet` fail
    with pytest.raises(landing.MissingDependencyError, match="pip install"):
        make_simulator(PybulletConfig(), n_envs=1, vehicle=VEHICLE, platform=PLATFORM)


# ------------------------------------------------------------------ rigid-body dynamics


def test_free_fall_matches_the_parabola(make_sim):
    sim = make_sim()
    z0, steps = 10.0, 250
    place(sim, (0.0, 0.0, z0))
    state = run(sim, steps)
    t = steps * DT
    # Bullet integrates semi-implicitly (velocity first): z lags the parabola by g dt t / 2.
    assert state.position_m[0, 2] == pytest.approx(z0 - G * t**2 / 2, abs=G * DT * t / 2 + 1e-4)
    assert state.velocity_m_s[0, 2] == pytest.approx(-G * t, rel=1e-9)
    np.testing.assert_allclose(state.position_m[0, :2], 0.0, atol=1e-12)


def test_body_z_force_of_weight_holds_altitude(make_sim):
    sim = make_sim()
    place(sim, (0.3, -0.2, 2.0), yaw_rad=0.7)
    state = run(sim, 500, wrench(1, (0.0, 0.0, MASS * G)))
    np.testing.assert_allclose(state.position_m[0], [0.3, -0.2, 2.0], atol=1e-3)
    np.testing.assert_allclose(state.velocity_m_s[0], 0.0, atol=1e-3)


def test_body_x_force_accelerates_a_yawed_vehicle_along_its_heading(make_sim):
    sim = make_sim()
    yaw, force_x = 1.0, 0.5
    place(sim, (0.0, 0.0, 3.0), yaw_rad=yaw)
    steps = 250
    state = run(sim, steps, wrench(1, (force_x, 0.0, MASS * G)))
    expected = force_x / MASS * steps * DT * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    np.testing.assert_allclose(state.velocity_m_s[0], expected, atol=2e-3 * np.linalg.norm(expected))


@pytest.mark.parametrize("roll, yaw", [(0.0, 0.0), (0.5, 1.2), (-0.8, -2.4)])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_body_torque_gives_angular_acceleration_about_that_body_axis(make_sim, roll, yaw, axis):
    sim = make_sim()
    place(sim, (0.0, 0.0, 5.0), quaternion_wxyz=quat_from_euler(roll, 0.0, yaw))
    torque = np.zeros(3)
    torque[axis] = 0.01
    steps = 20
    state = run(sim, steps, wrench(1, (0.0, 0.0, MASS * G), torque))
    expected = torque / INERTIA * steps * DT
    np.testing.assert_allclose(state.angular_velocity_rad_s[0], expected, rtol=1e-6, atol=1e-9)


# ------------------------------------------------------------------ platform and contact


AMPLITUDE_M, OMEGA_RAD_S = 2.0, 0.8  # the RPM 1.6 case: 1.6 m/s peak, 1.28 m/s^2 peak


def sinusoid(t):
    """Prescribed platform state x = A sin(omega t) at time ``t`` (one env)."""
    a, w = AMPLITUDE_M, OMEGA_RAD_S
    return PlatformState(np.array([[a * np.sin(w * t), 0.0, 0.0]]),
                         np.array([[a * w * np.cos(w * t), 0.0, 0.0]]),
                         np.array([[-a * w**2 * np.sin(w * t), 0.0, 0.0]]))


def test_platform_follows_a_prescribed_sinusoid(make_sim):
    sim = make_sim()
    place(sim, (5.0, 5.0, 3.0), platform=sinusoid(0.0))
    worst = 0.0
    for k in range(1000):
        sim.step(wrench(1, (0.0, 0.0, MASS * G)), sinusoid(k * DT))
        # After a step the body is where the prescription is one step later.
        body, then = sim.platform_state(), sinusoid((k + 1) * DT)
        worst = max(worst, float(np.abs(body.position_m - then.position_m).max()))
        # The velocity is what carries a vehicle: it must follow the prescribed acceleration and
        # not sag under gravity during the step.
        np.testing.assert_allclose(body.velocity_m_s, then.velocity_m_s, atol=1e-4)
    assert worst < 1e-3


def test_vehicle_rides_a_sinusoidal_platform(make_sim):
    sim = make_sim()
    place(sim, (0.0, 0.0, RESTING_Z), velocity_m_s=sinusoid(0.0).velocity_m_s, platform=sinusoid(0.0))
    for k in range(1000):
        sim.step(wrench(1), sinusoid(k * DT))
        if k % 100 == 99:
            state, then = sim.vehicle_state(), sinusoid((k + 1) * DT)
            np.testing.assert_allclose(state.position_m[0, :2], then.position_m[0, :2], atol=0.01)
            np.testing.assert_allclose(state.velocity_m_s[0, 0], then.velocity_m_s[0, 0], atol=0.02)
            assert sim.contacts().tolist() == [True]


def test_moving_platform_carries_a_resting_vehicle_and_reports_contact(make_sim):
    sim = make_sim()
    speed = 1.0
    # Sunk 0.1 mm into the platform, so that it touches before any step.
    place(sim, (0.0, 0.0, RESTING_Z - 1e-4), velocity_m_s=(speed, 0.0, 0.0),
          platform=platform_at(1, velocity_m_s=(speed, 0.0, 0.0)))
    assert sim.contacts().tolist() == [True]
    steps = 500
    for k in range(steps):
        sim.step(wrench(1), platform_at(1, (speed * k * DT, 0.0, 0.0), (speed, 0.0, 0.0)))
    state = sim.vehicle_state()
    assert state.velocity_m_s[0, 0] == pytest.approx(speed, rel=0.05)
    assert state.position_m[0, 0] == pytest.approx(speed * steps * DT, abs=0.05)
    assert state.position_m[0, 2] == pytest.approx(RESTING_Z, abs=5e-3)
    assert sim.contacts().tolist() == [True]

    place(sim, (0.0, 0.0, RESTING_Z + 0.5))  # in the air above the platform
    assert sim.contacts().tolist() == [False]
    run(sim, 20)
    assert sim.contacts().tolist() == [False]


def test_friction_coefficient_sets_the_grip_on_the_platform(make_sim):
    slippery = make_sim(config=PybulletConfig(friction_coefficient=0.0))
    place(slippery, (0.0, 0.0, RESTING_Z), platform=platform_at(1, velocity_m_s=(1.0, 0.0, 0.0)))
    for k in range(100):
        slippery.step(wrench(1), platform_at(1, (k * DT, 0.0, 0.0), (1.0, 0.0, 0.0)))
    # Without friction the platform slides away under the vehicle, which stays put.
    assert abs(slippery.vehicle_state().velocity_m_s[0, 0]) < 1e-3


@pytest.mark.parametrize("restitution", [0.0, 0.5])
def test_restitution_sets_the_bounce(make_sim, restitution):
    sim = make_sim(config=PybulletConfig(restitution=restitution))
    place(sim, (0.0, 0.0, RESTING_Z + 0.2))
    heights = []
    for _ in range(300):
        sim.step(wrench(1), platform_at(1))
        heights.append(sim.vehicle_state().position_m[0, 2] - RESTING_Z)
    impact = int(np.argmin(heights[:150]))  # free fall from 0.2 m takes 0.2 s = 100 steps
    rebound_m = max(heights[impact:])
    # A coefficient e rebounds to about e^2 times the drop height.
    assert rebound_m == pytest.approx(restitution**2 * 0.2, abs=0.015)


def _point(distance_m, normal_force_n):
    """A getContactPoints row with the fields that matter (8: distance, 9: normal force)."""
    return (0, 1, 2, -1, -1, (0, 0, 0), (0, 0, 0), (0, 0, 1), distance_m, normal_force_n) + (0.0,) * 4


def test_predictive_contact_points_do_not_count():
    from landing.plugins.sim_pybullet._world import _touching

    assert not _touching(())
    assert not _touching((_point(0.004, 0.0), _point(0.01, 0.0)))  # predictive only
    assert _touching((_point(0.004, 0.0), _point(-1e-4, 0.0)))  # penetrating
    assert _touching((_point(1e-5, 2.5),))  # pushing while just separating


def test_vehicle_on_the_ground_is_not_a_platform_contact(make_sim):
    sim = make_sim()
    place(sim, (3.0, 0.0, VEHICLE.collision_bottom_m + 0.01))
    state = run(sim, 200)
    assert state.position_m[0, 2] == pytest.approx(VEHICLE.collision_bottom_m, abs=5e-3)
    assert sim.contacts().tolist() == [False]


# ------------------------------------------------------------------ batching


def drop_onto_moving_platform(sim, start_m=None, steps=400):
    """Drop the vehicles onto platforms moving at 0.5 m/s under a small, uneven wrench.

    Vehicles start 0.3 m above their platform (or at ``start_m``); env 0 gets the wrench, the
    others just fall. Returns the env-local positions, (steps, N, 3).
    """
    n = sim.n_envs
    if start_m is None:
        start_m = np.tile([0.0, 0.0, RESTING_Z + 0.3], (n, 1))
    place(sim, start_m, platform=platform_at(n, velocity_m_s=(0.5, 0.0, 0.0)))
    w = wrench(n, (0.1, 0.0, 0.5 * MASS * G), (0.001, -0.002, 0.0005))
    for part in (w.rotor_forces_body_n, w.rotor_torques_body_nm, w.force_body_n, w.torque_body_nm):
        part[1:] = 0.0
    trajectory = []
    for k in range(steps):
        sim.step(w, platform_at(n, (0.5 * k * DT, 0.0, 0.0), (0.5, 0.0, 0.0)))
        trajectory.append(sim.vehicle_state().position_m.copy())
    return np.array(trajectory)


def test_environments_do_not_interact(make_sim):
    alone = drop_onto_moving_platform(make_sim(n_envs=1))
    assert alone[-1, 0, 2] == pytest.approx(RESTING_Z, abs=5e-3)  # env 0 lands on its platform
    sim = make_sim(n_envs=4)
    start = np.tile([0.0, 0.0, RESTING_Z + 0.3], (4, 1))
    # Put env 1's vehicle right inside env 0's, undoing the hidden grid offset.
    start[1] -= sim._offset[1] - sim._offset[0]
    together = drop_onto_moving_platform(sim, start)
    np.testing.assert_allclose(together[:, 0], alone[:, 0], atol=1e-9)
    # Env 1's vehicle fell through env 0's platform onto the ground (and not onto its own).
    assert together[-1, 1, 2] == pytest.approx(VEHICLE.collision_bottom_m, abs=5e-3)
    assert sim.contacts().tolist() == [True, False, True, True]


def test_masked_reset_moves_only_the_masked_environments(make_sim):
    sim = make_sim(n_envs=3)
    place(sim, (0.0, 0.0, 5.0))
    run(sim, 100, wrench(3, (0.2, 0.0, MASS * G)))
    before = sim.vehicle_state().copy()
    new = VehicleState.at_rest(np.array([[9.0, 9.0, 9.0], [1.0, 2.0, 3.0], [9.0, 9.0, 9.0]]), 0.5)
    new.velocity_m_s[1] = (0.0, 0.3, 0.0)
    sim.reset(np.array([False, True, False]), new, platform_at(3, (4.0, 0.0, 0.0)))
    after = sim.vehicle_state()
    for i in (0, 2):
        np.testing.assert_array_equal(after.position_m[i], before.position_m[i])
        np.testing.assert_array_equal(after.velocity_m_s[i], before.velocity_m_s[i])
    np.testing.assert_allclose(after.position_m[1], [1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(after.velocity_m_s[1], [0.0, 0.3, 0.0], atol=1e-12)
    np.testing.assert_allclose(after.quaternion_wxyz[1], new.quaternion_wxyz[1], atol=1e-12)
    np.testing.assert_allclose(sim.platform_state().position_m[:, 0], [0.0, 4.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="mask"):
        sim.reset(np.ones(2, dtype=bool), new, platform_at(3))


def test_resetting_one_environment_does_not_disturb_the_others(make_sim):
    undisturbed = drop_onto_moving_platform(make_sim(n_envs=2), steps=300)
    sim = make_sim(n_envs=2)
    drop_onto_moving_platform(sim, steps=0)
    trajectory = []
    for k in range(300):
        if k % 50 == 25:  # throw env 1's vehicle back into the air, mid-landing and after
            sim.reset(np.array([False, True]), VehicleState.at_rest(np.tile([0.0, 0.0, 1.0], (2, 1))),
                      platform_at(2, (0.5 * k * DT, 0.0, 0.0), (0.5, 0.0, 0.0)))
        w = wrench(2, (0.1, 0.0, 0.5 * MASS * G), (0.001, -0.002, 0.0005))
        w.force_body_n[1], w.torque_body_nm[1] = 0.0, 0.0
        sim.step(w, platform_at(2, (0.5 * k * DT, 0.0, 0.0), (0.5, 0.0, 0.0)))
        trajectory.append(sim.vehicle_state().position_m.copy())
    np.testing.assert_array_equal(np.array(trajectory)[:, 0], undisturbed[:, 0])
    assert np.array(trajectory)[-1, 1, 2] > undisturbed[-1, 1, 2] + 0.1  # env 1 was reset


def test_identical_runs_are_identical(make_sim):
    first = drop_onto_moving_platform(make_sim(n_envs=2))
    second = drop_onto_moving_platform(make_sim(n_envs=2))
    assert np.ptp(first[:, 0, 0]) > 0.1  # something happened: the vehicle moved and landed
    np.testing.assert_array_equal(first, second)


def test_close_disconnects_and_is_idempotent(make_sim):
    sim = make_sim()
    client = sim._client
    assert pybullet.isConnected(physicsClientId=client)
    sim.close()
    sim.close()
    assert not pybullet.isConnected(physicsClientId=client)
