"""The fused fast paths replay the per-step loop of 4f08110 exactly (bench/record_speed_fixture.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from landing.registry import build_registry

import importlib.util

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


class _Generic:
    """The same MuJoCo simulator without its compiled step: forces the generic per-step loop."""

    def __init__(self, inner):
        self.inner, self.n_envs, self.timestep_s = inner, inner.n_envs, inner.timestep_s
        self.features = inner.features - {"compiled_step"}

    def __getattr__(self, name):
        if name == "compiled_step":
            raise AttributeError(name)
        return getattr(self.inner, name)


def _fly(registry, config, generic: bool, poison_at: int | None = None, rotors=None) -> dict[str, np.ndarray]:
    import landing
    from landing.case import get_case
    from landing.env import SimulatedVehicle
    from landing.types import PlatformGeometry, Setpoints

    case = get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    sim = registry.build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                         timestep_s=config.timestep_s, gravity_m_s2=config.gravity_m_s2, seed=0)
    if generic:
        sim = _Generic(sim)
    motion = registry.build("platform_motion", "rpm", None, n_envs=2, case=case, rng=np.random.default_rng(1))
    fc = None
    if rotors is not None:
        from landing.flight import RotorsEmulation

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
        veh.advance(sp)
        st, ob = veh.vehicle_state(), veh.observation
        out.append(np.concatenate([st.position_m.ravel(), st.quaternion_wxyz.ravel(), ob.position_m.ravel(),
                                   ob.acceleration_m_s2.ravel(), veh.fc.cmd.ravel(), veh.diverged,
                                   veh.touchdown.engine_contact, veh.observer.samples_taken]))
    sim.close()
    return np.array(out)


@pytest.mark.parametrize("variant", ["noisy-delayed-observer", "attitude-decimation", "divergence"])
def test_fused_loop_equals_generic_loop(variant: str, tmp_path, monkeypatch) -> None:
    """Sensing ticks handed back to Python (noisy, delayed observer; a diverged state) and a
    decimated attitude controller give the generic loop's numbers exactly."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its instability warnings to MUJOCO_LOG.TXT here
    from landing.env import VehicleConfig
    from landing.flight import RotorsConfig
    from landing.observer import ObserverConfig

    config, poison, rotors = VehicleConfig(), None, None
    if variant == "noisy-delayed-observer":
        config = VehicleConfig(observer=ObserverConfig(noise_position_m=0.1, noise_velocity_m_s=0.25,
                                                       delay_samples=2, drop_probability=0.3))
    elif variant == "attitude-decimation":
        rotors = RotorsConfig(attitude_decimation=3)
    else:
        poison = 12
    reg = build_registry()
    fused, generic = _fly(reg, config, False, poison, rotors), _fly(reg, config, True, poison, rotors)
    np.testing.assert_array_equal(fused, generic)
    if variant == "divergence":
        assert fused[-1, -6] == 1.0  # env 0 diverged and was parked, in both loops


def test_disturbances_take_the_generic_loop() -> None:
    """A wrench disturbance is not in the kernel: the vehicle flies the generic loop while it is on."""
    import landing
    from landing.case import get_case
    from landing.env import SimulatedVehicle
    from landing.types import PlatformGeometry

    case = get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    reg = build_registry()
    sim = reg.build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                    timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    motion = reg.build("platform_motion", "rpm", None, n_envs=2, case=case)
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz)
    assert veh._fused.applies()
    veh.set_disturbance(np.array([True, False]), force_world_n=np.array([0.5, 0.0, 0.0]))
    assert not veh._fused.applies()
    veh.set_disturbance(np.array([True, False]), force_world_n=np.zeros(3))
    assert veh._fused.applies()
    sim.close()
