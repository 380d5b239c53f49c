"""The MuJoCo backend: rigid-body dynamics, prescribed platform, contact, batching, reset."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import landing
from landing.registry import build_registry
from landing.rotation import quat_from_euler, rotate
from landing.types import BodyWrench, PlatformState, VehicleState

pytest.importorskip("mujoco", reason="the mujoco package is not installed")

from landing.plugins.sim_mujoco import MujocoConfig  # noqa: E402

DT = 0.002
G = 9.8
V = landing.HUMMINGBIRD
PLATFORM = landing.PlatformGeometry()
REST_Z = PLATFORM.top_height_m + V.collision_bottom_m  # body origin of a vehicle on the platform


def make_sim(n: int = 1, config: MujocoConfig | None = None, **context):
    context = {"n_envs": n, "vehicle": V, "platform": PLATFORM, "timestep_s": DT,
               "gravity_m_s2": G, "seed": 0, **context}
    return build_registry().build("simulator", "mujoco", config, **context)


def wrench(force_body=None, torque_body=None, n: int = 1) -> BodyWrench:
    f = np.zeros((n, 3)) if force_body is None else np.array(force_body, float).reshape(n, 3)
    t = np.zeros((n, 3)) if torque_body is None else np.array(torque_body, float).reshape(n, 3)
    return BodyWrench(np.zeros((n, 4, 3)), np.zeros((n, 3)), f, t)


def still_platform(n: int = 1, position=None) -> PlatformState:
    p = np.zeros((n, 3)) if position is None else np.array(position, float).reshape(n, 3)
    return PlatformState(p, np.zeros((n, 3)), np.zeros((n, 3)))


def place(sim, vehicle: VehicleState, platform: PlatformState | None = None) -> None:
    sim.reset(np.ones(sim.n_envs, bool), vehicle, platform or still_platform(sim.n_envs))


def hover(n: int = 1) -> np.ndarray:
    f = np.zeros((n, 3))
    f[:, 2] = V.mass_kg * G
    return f


# ---------------------------------------------------------------- registration, contract


def test_registered_and_satisfies_protocol():
    reg = build_registry()
    assert "mujoco" in reg.names("simulator")
    sim = make_sim(2)
    assert isinstance(sim, landing.Simulator)
    assert sim.n_envs == 2 and sim.timestep_s == DT and "contact" in sim.features
    assert make_sim(np.int64(1)).n_envs == 1  # numpy integers are integers too
    s = sim.vehicle_state()
    assert s.position_m.shape == (2, 3) and s.quaternion_wxyz.shape == (2, 4)
    sim.close()


def test_registry_does_not_import_mujoco():
    code = ("import sys; import landing.plugins.sim_mujoco as p; from landing.registry import "
            "build_registry; build_registry(entry_points=False, plugins=[p]); "
            "sys.exit('mujoco' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("n_envs", [0, -1, 1.5, True])
def test_bad_n_envs(n_envs):
    with pytest.raises(landing.ConfigError, match="n_envs"):
        make_sim(n_envs)


@pytest.mark.parametrize("timestep_s", [0.0, -0.002, float("nan")])
def test_bad_timestep(timestep_s):
    with pytest.raises(landing.ConfigError, match="timestep_s"):
        make_sim(1, timestep_s=timestep_s)


def test_contact_timeconst_below_two_steps_is_rejected():
    with pytest.raises(landing.ConfigError, match="contact_timeconst_s"):
        make_sim(1, MujocoConfig(contact_timeconst_s=0.003))


@pytest.mark.parametrize("field,value", [
    ("solver_iterations", 0), ("solver_iterations", 2.5), ("ground_friction", -0.1),
    ("platform_friction", 11.0), ("contact_timeconst_s", 0.0), ("contact_dampratio", 0.0),
    ("env_spacing_m", 5.0), ("integrator", "RK4"), ("rotor_visuals", "yes")])
def test_config_validation_names_the_field(field, value):
    with pytest.raises(landing.ConfigError, match=field):
        MujocoConfig(**{field: value})


def test_integrator_accepts_its_value_string():
    from landing.plugins.sim_mujoco import MujocoIntegrator
    assert MujocoConfig(integrator="implicitfast").integrator is MujocoIntegrator.IMPLICITFAST


def test_missing_mujoco_is_a_missing_dependency_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` raise ImportError
    with pytest.raises(landing.MissingDependencyError, match="pip install"):
        make_sim(1)


# ---------------------------------------------------------------- rigid-body dynamics


def test_free_fall_matches_analytic():
    sim = make_sim(1)
    z0 = 5.0
    place(sim, VehicleState.at_rest([[3.0, -2.0, z0]]))  # beside the platform, 5 m up
    zero = wrench()
    for k in range(1, 251):  # 0.5 s: falls 1.2 m, far from the ground
        sim.step(zero, still_platform())
        t = k * DT
        s = sim.vehicle_state()
        # Semi-implicit Euler is off by g*dt*t/2 at most; a wrong g or sign is metres off.
        assert abs(s.position_m[0, 2] - (z0 - G * t * t / 2)) <= G * DT * t
        assert s.velocity_m_s[0, 2] == pytest.approx(-G * t, rel=1e-9)
    np.testing.assert_allclose(s.position_m[0, :2], [3.0, -2.0], atol=1e-12)


def test_weight_along_body_z_holds_altitude():
    sim = make_sim(1)
    place(sim, VehicleState.at_rest([[0.0, 0.0, 2.0]], yaw_rad=0.4))
    w = wrench(hover())
    for _ in range(500):  # 1 s
        sim.step(w, still_platform())
    s = sim.vehicle_state()
    np.testing.assert_allclose(s.position_m, [[0.0, 0.0, 2.0]], atol=1e-3)
    np.testing.assert_allclose(s.velocity_m_s, 0.0, atol=1e-6)


def test_body_x_force_on_yawed_vehicle_accelerates_along_heading():
    sim = make_sim(1)
    yaw, f_x = 0.6, 0.5
    place(sim, VehicleState.at_rest([[0.0, 0.0, 3.0]], yaw_rad=yaw))
    w = wrench([f_x, 0.0, V.mass_kg * G])
    for _ in range(250):
        sim.step(w, still_platform())
    t = 250 * DT
    expected = f_x / V.mass_kg * t * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    np.testing.assert_allclose(sim.vehicle_state().velocity_m_s[0], expected, atol=1e-9)


def test_body_torque_gives_angular_acceleration_about_body_axis():
    sim = make_sim(2)
    # Tilted and yawed so that body and world axes differ; a principal-axis spin has no
    # gyroscopic coupling, so omega_body = torque / inertia * t exactly.
    q = np.tile(quat_from_euler(0.3, -0.2, 0.8), (2, 1))
    place(sim, VehicleState(np.array([[0.0, 0.0, 3.0]] * 2), q, np.zeros((2, 3)), np.zeros((2, 3))))
    torque = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.003]])
    w = wrench(hover(2), torque, n=2)
    for _ in range(50):
        sim.step(w, still_platform(2))
    t = 50 * DT
    expected = torque / np.array(V.inertia_kg_m2) * t
    np.testing.assert_allclose(sim.vehicle_state().angular_velocity_rad_s, expected, atol=1e-9)


def test_angular_velocity_is_read_and_written_in_the_body_frame():
    sim = make_sim(1)
    q0 = quat_from_euler(0.5, 0.0, 0.0)[None]
    omega_body = np.array([[0.0, 0.0, 1.0]])  # spin about the tilted body z axis
    place(sim, VehicleState(np.array([[0.0, 0.0, 3.0]]), q0, np.zeros((1, 3)), omega_body))
    w = wrench(hover())
    for _ in range(50):
        sim.step(w, still_platform())
    s = sim.vehicle_state()
    np.testing.assert_allclose(s.angular_velocity_rad_s, omega_body, atol=1e-9)
    # q(t) = q0 * exp(omega_body t / 2): body z stays tilted by the roll of 0.5 rad.
    body_z_world = rotate(s.quaternion_wxyz, np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(body_z_world, rotate(q0, np.array([[0.0, 0.0, 1.0]])), atol=1e-9)
    assert rotate(s.quaternion_wxyz, np.array([[1.0, 0.0, 0.0]]))[0, 1] == pytest.approx(
        np.sin(0.1) * np.cos(0.5), abs=1e-9)


# ---------------------------------------------------------------- platform and contact


def test_platform_follows_prescribed_sinusoid():
    sim = make_sim(2)
    r, v_mp = 2.0, 1.6
    omega = v_mp / r
    phase = np.array([0.0, 1.3])

    def state(t):
        p = np.zeros((2, 3))
        v = np.zeros((2, 3))
        p[:, 0] = r * np.sin(omega * t + phase)
        v[:, 0] = r * omega * np.cos(omega * t + phase)
        p[:, 1] = 0.5 * r * np.sin(0.5 * omega * t + phase)
        v[:, 1] = 0.25 * r * omega * np.cos(0.5 * omega * t + phase)
        return PlatformState(p, v, np.zeros((2, 3)))

    place(sim, VehicleState.at_rest([[0.0, 0.0, 3.0]] * 2), state(0.0))
    w = wrench(hover(2), n=2)
    worst = 0.0
    for k in range(2500):  # 5 s
        sim.step(w, state(k * DT))
        worst = max(worst, np.abs(sim.platform_position_m() - state((k + 1) * DT).position_m).max())
    assert worst < 1e-3


def moving_platform_run(config: MujocoConfig | None = None, steps: int = 500):
    """Env 0: vehicle put at rest on a platform moving at 1 m/s; env 1: vehicle hovering high."""
    sim = make_sim(2, config)
    vel = np.array([[1.0, 0.0, 0.0]] * 2)
    place(sim, VehicleState.at_rest([[0.0, 0.0, REST_Z], [0.0, 0.0, 2.0]]),
          PlatformState(np.zeros((2, 3)), vel, np.zeros((2, 3))))
    w = wrench(np.array([[0.0, 0.0, 0.0], hover()[0]]), n=2)
    for k in range(steps):
        pos = np.zeros((2, 3))
        pos[:, 0] = k * DT
        sim.step(w, PlatformState(pos, vel, np.zeros((2, 3))))
    return sim


def test_vehicle_resting_on_moving_platform_is_carried():
    sim = moving_platform_run()
    s = sim.vehicle_state()
    assert s.velocity_m_s[0, 0] == pytest.approx(1.0, rel=0.05)
    assert abs(s.position_m[0, 0] - 1.0) < 0.1  # stays on the platform
    assert s.position_m[0, 2] == pytest.approx(REST_Z, abs=2e-3)
    assert sim.contacts().tolist() == [True, False]


def test_frictionless_platform_does_not_carry_the_vehicle():
    # Guards the friction mixing: the platform's coefficient, not the vehicle's, must apply.
    # 0.3 s: the platform slides 0.3 m under the vehicle, which is still on its top.
    sim = moving_platform_run(MujocoConfig(platform_friction=0.0), steps=150)
    assert abs(sim.vehicle_state().velocity_m_s[0, 0]) < 0.01
    assert sim.contacts()[0]


def test_contacts_false_in_the_air_and_on_the_ground():
    sim = make_sim(2)
    place(sim, VehicleState.at_rest([[0.0, 0.0, 2.0], [3.0, 0.0, V.collision_bottom_m]]))
    sim.step(wrench(hover(2), n=2), still_platform(2))
    assert sim.contacts().tolist() == [False, False]  # ground contact is not platform contact


def test_environments_do_not_interact():
    # Both vehicles drop from the same env-local point; only env 0 has its platform below it.
    start = VehicleState.at_rest([[0.0, 0.0, 0.8]] * 2)
    platforms = still_platform(2, [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    sim = make_sim(2)
    place(sim, start, platforms)
    singles = [make_sim(1) for _ in range(2)]
    for i, single in enumerate(singles):
        place(single, VehicleState.at_rest([[0.0, 0.0, 0.8]]),
              still_platform(1, platforms.position_m[i]))
    zero2, zero1 = wrench(n=2), wrench()
    for _ in range(400):
        sim.step(zero2, platforms)
        for i, single in enumerate(singles):
            single.step(zero1, still_platform(1, platforms.position_m[i]))
    z = sim.vehicle_state().position_m[:, 2]
    assert z[0] == pytest.approx(REST_Z, abs=2e-3)             # landed on its platform
    assert z[1] == pytest.approx(V.collision_bottom_m, abs=2e-3)  # fell to the ground
    for i, single in enumerate(singles):
        np.testing.assert_allclose(sim.vehicle_state().position_m[i],
                                   single.vehicle_state().position_m[0], atol=1e-9)


# ---------------------------------------------------------------- reset, determinism


def test_reset_with_mask_touches_only_masked_envs():
    sim = make_sim(3)
    place(sim, VehicleState.at_rest([[0.0, 0.0, 2.0]] * 3), still_platform(3))
    w = wrench([[0.2, 0.0, 8.0], [0.0, 0.1, 7.0], [0.1, 0.1, 6.0]], [[0.001, 0, 0]] * 3, n=3)
    for _ in range(20):
        sim.step(w, still_platform(3))
    before = sim.vehicle_state()
    q = quat_from_euler(0.1, 0.2, 0.3)
    new = VehicleState(np.full((3, 3), 1.5), np.tile(q, (3, 1)), np.full((3, 3), 0.25),
                       np.full((3, 3), -0.5))
    new_platform = PlatformState(np.full((3, 3), 0.7), np.full((3, 3), 0.3), np.zeros((3, 3)))
    sim.reset(np.array([False, True, False]), new, new_platform)
    after = sim.vehicle_state()
    for field in ("position_m", "quaternion_wxyz", "velocity_m_s", "angular_velocity_rad_s"):
        got, old, want = getattr(after, field), getattr(before, field), getattr(new, field)
        np.testing.assert_array_equal(got[[0, 2]], old[[0, 2]])
        np.testing.assert_allclose(got[1], want[1], atol=1e-12)
    np.testing.assert_allclose(sim.platform_position_m()[1], 0.7)
    np.testing.assert_array_equal(sim.platform_position_m()[[0, 2]], 0.0)
    xfrc = sim.mj_data.xfrc_applied[sim.mj_model.body("vehicle1").id]
    assert not xfrc.any() and sim.mj_data.xfrc_applied[sim.mj_model.body("vehicle0").id].any()


def test_reset_with_bad_mask_shape_is_rejected():
    sim = make_sim(2)
    with pytest.raises(landing.ConfigError, match="mask"):
        sim.reset(np.ones(3, bool), VehicleState.at_rest([[0, 0, 1.0]] * 2), still_platform(2))


def _rollout(sim, steps: int, seed: int) -> np.ndarray:
    """Random wrenches around hover over a moving platform, landing included."""
    n = sim.n_envs
    rng = np.random.default_rng(seed)
    out = []
    for k in range(steps):
        f = hover(n) * rng.uniform(0.0, 1.2, (n, 1)) + rng.normal(0, 0.05, (n, 3))
        pos = np.zeros((n, 3))
        pos[:, 0] = 0.5 * np.sin(k * DT)
        vel = np.zeros((n, 3))
        vel[:, 0] = 0.5 * np.cos(k * DT)
        sim.step(wrench(f, rng.normal(0, 1e-3, (n, 3)), n=n), PlatformState(pos, vel, vel * 0))
        s = sim.vehicle_state()
        out.append(np.concatenate([s.position_m, s.quaternion_wxyz, s.velocity_m_s,
                                   s.angular_velocity_rad_s, sim.contacts()[:, None]], axis=1))
    return np.array(out)


def test_same_inputs_give_identical_trajectories():
    start = VehicleState.at_rest([[0.0, 0.0, REST_Z + 0.05], [0.2, 0.0, REST_Z + 0.1]])
    runs = []
    for _ in range(2):
        sim = make_sim(2)
        place(sim, start)
        runs.append(_rollout(sim, 300, seed=7))
    assert runs[0][:, :, -1].any()  # the rollout does include contact
    np.testing.assert_array_equal(runs[0], runs[1])


def test_reset_env_replays_like_a_fresh_simulator():
    # Start in contact, so that the first step's solver would use a stale warm start.
    start = VehicleState.at_rest([[0.0, 0.0, REST_Z - 0.0005]])
    fresh = make_sim(1)
    place(fresh, start)
    used = make_sim(1)
    place(used, VehicleState.at_rest([[0.3, 0.1, REST_Z + 0.2]]))
    _rollout(used, 200, seed=3)  # an earlier episode with contact leaves solver warm start
    place(used, start)
    np.testing.assert_array_equal(_rollout(used, 200, seed=7), _rollout(fresh, 200, seed=7))


def test_world_frame_wrench_matches_body_frame_wrench():
    if "force_world_n" not in {f.name for f in dataclasses.fields(BodyWrench)}:
        pytest.skip("BodyWrench has no world-frame fields in this version of landing")
    q = quat_from_euler(0.3, -0.2, 0.8)[None]
    start = VehicleState(np.array([[0.0, 0.0, 3.0]]), q, np.zeros((1, 3)), np.zeros((1, 3)))
    body, world = make_sim(1), make_sim(1)
    place(body, start)
    place(world, start)
    f, t = np.array([[0.4, -0.3, 7.5]]), np.array([[0.002, -0.001, 0.003]])
    for _ in range(100):
        body.step(wrench(f, t), still_platform())
        qw = world.vehicle_state().quaternion_wxyz
        world.step(dataclasses.replace(wrench(f, t), force_world_n=rotate(qw, f),
                                       torque_world_nm=rotate(qw, t)), still_platform())
    np.testing.assert_allclose(world.vehicle_state().position_m, body.vehicle_state().position_m,
                               atol=1e-12)
    np.testing.assert_allclose(world.vehicle_state().angular_velocity_rad_s,
                               body.vehicle_state().angular_velocity_rad_s, atol=1e-12)


def test_vehicle_state_arrays_are_not_aliases_of_the_engine():
    sim = make_sim(1)
    place(sim, VehicleState.at_rest([[0.0, 0.0, 2.0]]))
    s = sim.vehicle_state()
    for field in ("position_m", "quaternion_wxyz", "velocity_m_s", "angular_velocity_rad_s"):
        getattr(s, field)[:] = 99.0
    s = sim.vehicle_state()
    assert s.position_m[0, 2] == 2.0 and s.quaternion_wxyz[0, 0] == 1.0
    assert not s.velocity_m_s.any() and not s.angular_velocity_rad_s.any()
