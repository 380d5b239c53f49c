"""The fused fast paths replay the per-step loop of 4f08110 exactly (bench/record_speed_fixture.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from landing.registry import build_registry
from landing.testing import WithoutCompiledStep

_spec = importlib.util.spec_from_file_location(
    "record_speed_fixture", Path(__file__).parents[1] / "bench" / "record_speed_fixture.py")
fixture = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fixture)

DATA = np.load(Path(__file__).parent / "data" / "speed_fixture.npz")


@pytest.mark.parametrize("motion", fixture.MOTIONS)
@pytest.mark.parametrize("sim", fixture.SIMULATORS)
def test_trajectories_match_the_per_step_loop(sim: str, motion: str) -> None:
    got = fixture.scenario(build_registry(), sim, motion)
    for key, arr in got.items():
        ref = DATA[f"{sim}/{motion}/{key}"]
        if arr.dtype == bool or arr.dtype.kind == "i":
            np.testing.assert_array_equal(arr, ref, err_msg=key)
        else:
            np.testing.assert_allclose(arr, ref, rtol=0, atol=1e-9, equal_nan=True, err_msg=key)


_Generic = WithoutCompiledStep


def _fly(registry, config, generic: bool, poison_at: int | None = None, rotors=None,
         wind_change_at: int | None = None) -> dict[str, np.ndarray]:
    import landing
    from landing.case import get_case
    from landing.types import PlatformGeometry, Setpoints
    from landing.vehicle.simulated import SimulatedVehicle

    case = get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    sim = registry.build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                         timestep_s=config.timestep_s, gravity_m_s2=config.gravity_m_s2, seed=0)
    if generic:
        sim = _Generic(sim)
    motion = registry.build("platform_motion", "rpm", None, n_envs=2, case=case, rng=np.random.default_rng(1))
    fc = None
    if rotors is not None:
        from landing.vehicle.flight import RotorsEmulation

        fc = RotorsEmulation(landing.HUMMINGBIRD, 2, config.timestep_s, rotors, config.gravity_m_s2)
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz,
                           config=config, seed=2, flight_controller=fc)
    assert (veh._fused is None) == generic
    sp = Setpoints.hold(2, -0.3)
    veh.reset(np.ones(2, bool), np.array([[0.2, 0.0, 1.0], [-0.3, 0.2, 1.4]]), 0.0, sp)
    out = []
    for k in range(40):
        sp.pitch_rad[:] = 0.1 * np.sin(0.4 * k)
        if poison_at is not None and k >= poison_at and veh._global_steps % 5 == 0 and not veh.diverged.any():
            # the last step left env 0 non-finite right before a sensing tick: the divergence
            # handling parks it (a later step would see MuJoCo's own reset instead)
            sim.mj_data.qvel[0] = np.nan
            veh._state = sim.vehicle_state()
        if k == wind_change_at:  # a randomizer's new mean wind for env 1, mid-episode, between ticks
            veh.wind.set_mean(np.array([False, True]), 4.0, 200.0, -0.3)
            veh.refresh_disturbance()
        veh.advance(sp)
        st, ob = veh.vehicle_state(), veh.observation
        out.append(np.concatenate([st.position_m.ravel(), st.quaternion_wxyz.ravel(), ob.position_m.ravel(),
                                   ob.acceleration_m_s2.ravel(), veh.fc.cmd.ravel(), veh.diverged,
                                   veh.touchdown.engine_contact, veh.observer.samples_taken]))
    sim.close()
    return np.array(out)


@pytest.mark.parametrize("variant", ["noisy-delayed-observer", "attitude-decimation", "divergence",
                                     "steady-wind-force-torque", "wind-changed-mid-interval"])
def test_fused_loop_equals_generic_loop(variant: str, tmp_path, monkeypatch) -> None:
    """Sensing ticks handed back to Python (noisy, delayed observer; a diverged state), a
    decimated attitude controller and steady disturbances (mean wind, external force and
    torque; a mean wind changed between ticks, as training randomization does) give the
    generic loop's numbers exactly."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its instability warnings to MUJOCO_LOG.TXT here
    from landing.vehicle.disturbance import DisturbanceConfig
    from landing.vehicle.flight import RotorsConfig
    from landing.vehicle.observer import ObserverConfig
    from landing.vehicle.simulated import VehicleConfig
    from landing.vehicle.wind import WindConfig

    config, poison, rotors, change = VehicleConfig(), None, None, None
    steady = DisturbanceConfig(wind=WindConfig(speed_m_s=3.0, direction_deg=30.0, vertical_m_s=0.2),
                               external_force_world_n=(0.3, -0.1, 0.0), external_torque_body_nm=(0.0, 0.0, 0.004))
    if variant == "noisy-delayed-observer":
        config = VehicleConfig(observer=ObserverConfig(noise_position_m=0.1, noise_velocity_m_s=0.25,
                                                       delay_samples=2, drop_probability=0.3))
    elif variant == "attitude-decimation":
        rotors = RotorsConfig(attitude_decimation=3)
    elif variant == "divergence":
        poison = 12
    elif variant == "steady-wind-force-torque":
        config = VehicleConfig(disturbance=steady, observer=ObserverConfig(delay_samples=1))
    else:
        change = 15
    reg = build_registry()
    fused = _fly(reg, config, False, poison, rotors, change)
    generic = _fly(reg, config, True, poison, rotors, change)
    np.testing.assert_array_equal(fused, generic)
    if variant in ("steady-wind-force-torque", "wind-changed-mid-interval"):  # the wind moved the vehicles
        calm = _fly(reg, VehicleConfig(observer=config.observer), False)
        assert np.abs(fused[-1, :6] - calm[-1, :6]).max() > 1e-3
    if variant == "divergence":
        assert fused[-1, -6] == 1.0  # env 0 diverged and was parked, in both loops


def test_steady_disturbances_stay_in_the_kernel_and_gusts_take_the_generic_loop() -> None:
    """Steady disturbances are folded in the kernel; Dryden gusts (drawn per tick in Python)
    send the vehicle to the generic loop."""
    import landing
    from landing.case import get_case
    from landing.types import PlatformGeometry
    from landing.vehicle.simulated import SimulatedVehicle

    case = get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    reg = build_registry()
    sim = reg.build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                    timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    motion = reg.build("platform_motion", "rpm", None, n_envs=2, case=case)
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz)
    assert veh._fused.applies()
    veh.set_disturbance(np.array([True, False]), force_world_n=np.array([0.5, 0.0, 0.0]))
    assert veh._fused.applies() and veh.disturbed
    sim.close()
    from landing.vehicle.disturbance import DisturbanceConfig
    from landing.vehicle.simulated import VehicleConfig
    from landing.vehicle.wind import GustModel, WindConfig

    gusty = VehicleConfig(disturbance=DisturbanceConfig(wind=WindConfig(speed_m_s=2.0, gusts=GustModel.DRYDEN)))
    sim = reg.build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                    timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz,
                           config=gusty)
    assert not veh._fused.applies()
    sim.close()


def test_parking_ended_trials_changes_no_outcome() -> None:
    """Lifting ended trials off their platforms (so the engine stops solving their contacts)
    leaves every trial's outcome as it was, touchdown record and engine contact included."""
    import landing.runs as runlib
    from landing.evaluation.trials import run_trials, trial_seed
    from landing.runs.config import load_run_config
    from landing.types import PlatformGeometry

    reg = build_registry()
    cfg = load_run_config(reg, {}, {"controller": "pi"}, {})
    case, comp = cfg.case, reg.get("controller", "pi")
    sim, motion = runlib.simulator_factory(reg, cfg, case), runlib.motion_factory(reg, case)
    out = {}
    for park in (None, 0.5):
        out[park] = run_trials(
            lambda m: comp.build(cfg.component("controller")[1], case=case, n_envs=m, vehicle=cfg.body),
            lambda m: sim(m, cfg.body), lambda m: motion(case.scenario("eight"), m), case, cfg.body,
            PlatformGeometry(size_xy_m=case.platform_size_m), cfg.eval.vehicle, 24,
            trial_seed(5, "eight", "noiseless", 0), park_after_s=park)
    assert out[0.5]["touchdown"].sum() >= 20  # most trials ended early enough to be parked
    for key, ref in out[None].items():
        np.testing.assert_array_equal(out[0.5][key], ref, err_msg=key)


def test_skipping_collision_detection_out_of_reach_changes_no_outcome(monkeypatch) -> None:
    """The fused loop skips MuJoCo's collision detection over intervals in which no vehicle can
    reach its platform or the ground; landings (engine contacts, touchdown records, parking)
    come out exactly as with detection in every step, and the skip did engage, and stopped
    before the touchdowns."""
    import dataclasses

    import landing.runs as runlib
    from landing.evaluation.trials import run_trials, trial_seed
    from landing.plugins.sim_mujoco import _simulator
    from landing.runs.config import load_run_config
    from landing.types import PlatformGeometry

    reg = build_registry()
    cfg = load_run_config(reg, {}, {"controller": "pi"}, {})
    case, comp = cfg.case, reg.get("controller", "pi")
    sim, motion = runlib.simulator_factory(reg, cfg, case), runlib.motion_factory(reg, case)
    original = _simulator.MujocoSimulator.compiled_step
    calls: list[bool] = []

    def counted(self):
        c = original(self)
        return dataclasses.replace(c, skip_contacts=lambda skip: (calls.append(bool(skip)), c.skip_contacts(skip)))

    def without(self):
        return dataclasses.replace(original(self), skip_contacts=None)

    out = {}
    for mode, patch in (("skip", counted), ("always", without)):
        monkeypatch.setattr(_simulator.MujocoSimulator, "compiled_step", patch)
        out[mode] = run_trials(
            lambda m: comp.build(cfg.component("controller")[1], case=case, n_envs=m, vehicle=cfg.body),
            lambda m: sim(m, cfg.body), lambda m: motion(case.scenario("rpm1.2"), m), case, cfg.body,
            PlatformGeometry(size_xy_m=case.platform_size_m), cfg.eval.vehicle, 12,
            trial_seed(7, "rpm1.2", "noiseless", 0))
    assert out["always"]["touchdown"].all() and out["always"]["engine_contact"].sum() >= 6  # the engine saw landings
    assert sum(calls) > len(calls) / 2 and not all(calls)  # skipped most of the descent, not the landings
    for key, ref in out["always"].items():
        np.testing.assert_array_equal(out["skip"][key], ref, err_msg=key)


def _fly_latency(registry, compiled: bool) -> np.ndarray:
    """Three vehicles with their own sensing latency (0, 2 and 1 ticks), one of them reset with a
    new latency mid-flight (as training randomization does) and the longest latency raised."""
    import landing
    from landing.case import get_case
    from landing.types import PlatformGeometry, Setpoints
    from landing.vehicle.simulated import SimulatedVehicle, VehicleConfig

    case, n = get_case("simulation-rpm1.6"), 3
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    sim = registry.build("simulator", "mujoco", None, n_envs=n, vehicle=landing.HUMMINGBIRD, platform=geometry,
                         timestep_s=0.002, gravity_m_s2=9.81, seed=0)
    if not compiled:
        sim = _Generic(sim)
    motion = registry.build("platform_motion", "rpm", None, n_envs=n, case=case, rng=np.random.default_rng(1))
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz,
                           config=VehicleConfig(), seed=2)
    if not compiled:
        veh._fast_sense = None  # the observer's own Python tick
    assert (veh._fused is not None) == compiled
    start = np.array([[0.2, 0.0, 1.0], [-0.3, 0.2, 1.4], [0.1, -0.2, 1.2]])
    veh.observer.set_params(np.ones(n, bool), delay_samples=np.array([0, 2, 1]))
    sp = Setpoints.hold(n, -0.3)
    veh.reset(np.ones(n, bool), start, 0.0, sp)
    assert veh.observer._compiled and not veh.observer._plain
    out = []
    for k in range(40):
        sp.pitch_rad[:] = 0.1 * np.sin(0.4 * k)
        if k == 15:  # env 1 starts a new episode with 3 ticks of latency (a longer delay line)
            one = np.array([False, True, False])
            veh.observer.set_params(one, delay_samples=np.array([3]))
            veh.reset(one, start, 0.0, sp)
        veh.advance(sp)
        st, ob = veh.vehicle_state(), veh.observation
        out.append(np.concatenate([st.position_m.ravel(), ob.position_m.ravel(), ob.velocity_m_s.ravel(),
                                   ob.acceleration_m_s2.ravel(), ob.time_s, veh.fc.cmd.ravel(),
                                   veh.observer.samples_taken]))
    sim.close()
    return np.array(out)


def test_compiled_delay_line_equals_the_observers_python_tick(tmp_path, monkeypatch) -> None:
    """Latency alone stays in the compiled tick (training randomizes it): per-env delays, a
    reset with a new, longer delay mid-flight, give the Python observer's numbers exactly."""
    monkeypatch.chdir(tmp_path)
    reg = build_registry()
    compiled, python = _fly_latency(reg, True), _fly_latency(reg, False)
    np.testing.assert_array_equal(compiled, python)
    t_obs = compiled[10, 36:39]  # the observations' sample times: env 1 two ticks behind env 0, env 2 one
    np.testing.assert_allclose(t_obs[0] - t_obs[1:], [0.02, 0.01], atol=1e-12)
