"""Speed of the simulated vehicle: simulated seconds per wall second.

Two figures from one run, so their ratio is meaningful on a shared machine (and each also per
CPU second of this process, which a busy machine does not inflate): the full stack
(physics, flight-controller emulation, observer, touchdown test, the agent-rate loop) and the
physics alone (the same simulator stepped with a constant hover wrench, no Python control).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .case import get_case
from .env import SimulatedVehicle, VehicleConfig
from .errors import ConfigError
from .types import HUMMINGBIRD, BodyWrench, PlatformGeometry, Setpoints, VehicleState

__all__ = ["bench"]


def bench(registry: Any, sim: str, envs: int, seconds: float = 5.0, case_name: str = "simulation-rpm1.6",
          config: VehicleConfig = VehicleConfig()) -> dict[str, Any]:
    """Measure ``seconds`` of simulated time for ``envs`` hovering vehicles over rpm platforms."""
    if envs < 1:
        raise ConfigError(f"--envs {envs}: need at least 1 environment")
    if not seconds > 0:
        raise ConfigError(f"--seconds {seconds}: must be > 0")
    case = get_case(case_name)
    comp = registry.get("simulator", sim)
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)

    def make() -> Any:
        return comp.build(None, n_envs=envs, vehicle=HUMMINGBIRD, platform=geometry, timestep_s=config.timestep_s,
                          gravity_m_s2=config.gravity_m_s2, seed=0)

    rng = np.random.default_rng(0)
    start = np.stack([rng.uniform(-3, 3, envs), rng.uniform(-3, 3, envs), np.full(envs, 3.0)], axis=1)
    motion = registry.build("platform_motion", "rpm", n_envs=envs, case=case)
    # full stack
    veh = SimulatedVehicle(make(), motion, vehicle=HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz,
                           config=config)
    sp = Setpoints.hold(envs, -0.1, case.eval_yaw_rel_rad)
    veh.reset(np.ones(envs, bool), start, 0.0, sp)
    veh.advance(sp)  # compile and warm up
    n_agent = max(1, int(round(seconds * case.f_ag_hz)))
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n_agent):
        sp.pitch_rad[:] = 0.05 * np.sin(0.3 * k)
        veh.advance(sp)
    full_wall, full_cpu = time.perf_counter() - t0, time.process_time() - c0
    simulated = n_agent / case.f_ag_hz
    veh.sim.close()
    # physics only: the same simulator, a constant hover wrench, the platform prescribed
    simulator = make()
    simulator.reset(np.ones(envs, bool), VehicleState.at_rest(start), motion.state(np.zeros(envs)))
    nr = len(HUMMINGBIRD.rotor_angles_rad)
    hover = HUMMINGBIRD.mass_kg * config.gravity_m_s2
    rotor = np.zeros((envs, nr, 3))
    rotor[:, :, 2] = hover / nr
    force = np.zeros((envs, 3))
    force[:, 2] = hover
    wrench = BodyWrench(rotor, np.zeros((envs, 3)), force, np.zeros((envs, 3)), force.copy(), np.zeros((envs, 3)))
    n_phys = int(round(simulated / config.timestep_s))
    plat = motion.state(np.zeros(envs))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_phys):
        simulator.step(wrench, plat)
        simulator.vehicle_state()
    phys_wall, phys_cpu = time.perf_counter() - t0, time.process_time() - c0
    simulator.close()
    return {"sim": sim, "envs": envs, "simulated_s": simulated,
            "realtime_factor": simulated * envs / full_wall, "physics_realtime_factor": simulated * envs / phys_wall,
            "realtime_factor_per_env": simulated / full_wall, "wall_s": full_wall + phys_wall,
            # CPU-time figures: what an idle core would give (the machines here are shared)
            "realtime_factor_cpu": simulated * envs / full_cpu, "physics_realtime_factor_cpu": simulated * envs / phys_cpu}
