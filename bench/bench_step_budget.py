"""Where each microsecond of a physics step goes, before (the generic per-step loop, as at
4f08110) and after (the fused loop of landing.fastpath), MuJoCo, N = 1 and 4, in one run.

    python bench/bench_step_budget.py [--reps 4000]

Every figure is CPU time of this process per physics step (us), the median of five repeats;
"sensing tick" items are per tick divided by the 5 physics steps per tick, "agent interval"
items per interval divided by its physics steps. The parts are measured one by one in loops,
so they need not add up to the whole exactly (caches, branch predictors); the whole is
measured as it runs. Successor of bench_kernels.py, which timed the flight-controller kernel
alone (still below as "attitude + motor kernel").
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np

import landing
from landing.case import get_case
from landing.registry import build_registry
from landing.types import PlatformGeometry, Setpoints
from landing.vehicle.flight import _attitude_motor_kernel
from landing.vehicle.simulated import SimulatedVehicle
from landing.testing import WithoutCompiledStep


@numba.njit
def _bare_engine(step1, step2, m, d, n):
    for _ in range(n):
        step1(m, d)
        step2(m, d)


def per_call_us(fn, reps: int, setup=None) -> float:
    fn()
    out = []
    for _ in range(5):
        if setup is not None:
            setup()
        c0 = time.process_time()
        for _ in range(reps):
            fn()
        out.append((time.process_time() - c0) / reps * 1e6)
    return statistics.median(out)


_Generic = WithoutCompiledStep


def vehicle(reg, case, n: int, generic: bool) -> SimulatedVehicle:
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    sim = reg.build("simulator", "mujoco", None, n_envs=n, vehicle=landing.HUMMINGBIRD, platform=geometry,
                    timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    if generic:
        sim = _Generic(sim)
    motion = reg.build("platform_motion", "rpm", n_envs=n, case=case)
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=case.f_ag_hz)
    if generic:
        veh._fast_sense = None  # the Python sensing tick too: the loop exactly as at 4f08110
    sp = Setpoints.hold(n, 0.0)
    veh.reset(np.ones(n, bool), np.tile([0.0, 0.0, 3.0], (n, 1)), 0.0, sp)
    veh.advance(sp)
    return veh


def budget(reg, case, n: int, reps: int) -> list[tuple[str, float, float]]:
    """(item, before us/step, after us/step)."""
    steps_per_interval = 1.0 / case.f_ag_hz / 0.002
    rows = []
    gen, fus = vehicle(reg, case, n, True), vehicle(reg, case, n, False)
    sp = Setpoints.hold(n, 0.0)
    # the whole, as it runs (first, on fresh vehicles)
    whole_gen = per_call_us(lambda: gen.advance(sp), max(reps // 20, 20)) / steps_per_interval
    whole_fus = per_call_us(lambda: fus.advance(sp), max(reps // 20, 20)) / steps_per_interval
    # the engine on the same model, hovering: each repeat restarts from the hover start
    sim = fus.sim
    m, d, mj = sim.mj_model, sim.mj_data, sim._mj
    hover = gen.fc.physics_step(gen.sim.vehicle_state())  # a hover wrench, held by MuJoCo's xfrc_applied
    start = fus.vehicle_state().copy()

    def restart() -> None:
        sim.reset(np.ones(n, bool), start, fus.platform_state())
        sim.step(hover, fus.platform_state())

    engine_py = per_call_us(lambda: mj.mj_step(m, d), min(reps, 1000), restart)
    c = sim.compiled_step()
    in_kernel = per_call_us(lambda: _bare_engine(c.step1, c.step2, c.model, c.data, 100),
                            max(min(reps, 1000) // 100, 5), restart) / 100
    rows.append(("engine: mj_step from Python", engine_py, engine_py))
    rows.append(("engine: mj_step1 + mj_step2 from compiled code", 0.0, in_kernel))
    # generic loop parts, per physics step
    state = gen.sim.vehicle_state()
    wrench = gen.fc.physics_step(state)
    ps = gen.platform_state()
    step_us = per_call_us(lambda: gen.sim.step(wrench, ps), reps)
    read_us = per_call_us(lambda: gen.sim.vehicle_state(), reps)
    fc_us = per_call_us(lambda: gen.fc.physics_step(state), reps)
    fc = gen.fc.controller
    args = (state.quaternion_wxyz, state.angular_velocity_rad_s, state.velocity_m_s, gen.fc.cmd, fc.rotor_speed,
            fc._speed_cmd, True, fc._params, fc._gains, fc._acc_to_speed2, fc._directions, fc._rotor_pos, fc._out)
    kernel_us = per_call_us(lambda: _attitude_motor_kernel(*args), reps)
    t = gen.t_local.copy()
    sense_us = per_call_us(lambda: gen._sense(state, ps, t), reps // 5) / 5
    rows += [("simulator.step wrapper (incl. mj_step1/2)", step_us, 0.0),
             ("simulator.vehicle_state (copies)", read_us, 0.0),
             ("flight controller call", fc_us - kernel_us, 0.0),
             ("attitude + motor kernel (Python call)", kernel_us, 0.0),
             ("sensing tick in Python (/5)", sense_us, 0.0)]
    # per-interval Python work, both loops
    times = gen.t_local[None, :] + 0.002 * np.arange(int(round(steps_per_interval)) + 1)[:, None]
    motion_us = per_call_us(lambda: gen.motion.state(times), reps // 5) / steps_per_interval
    setp_us = per_call_us(lambda: gen.set_setpoints(sp), reps // 5) / steps_per_interval
    plat = fus.motion.state(times)
    args0 = (0, 0, plat.position_m, plat.velocity_m_s, plat.acceleration_m_s2, times)
    run0_us = per_call_us(lambda: fus._fused.run(*args0), reps // 5) / steps_per_interval
    rows += [("per interval: platform motion (/steps)", motion_us, motion_us),
             ("per interval: set-points (/steps)", setp_us, setp_us),
             ("per interval: fused kernel dispatch (/steps)", 0.0, run0_us)]
    rows.append(("WHOLE: advance() per physics step", whole_gen, whole_fus))
    # inside the fused kernel: whole minus engine and the measured Python parts
    inside = whole_fus - in_kernel - motion_us - setp_us - run0_us
    rows.insert(-1, ("rest: compiled control + sensing, _run's Python (whole - parts)", 0.0, inside))
    rest_gen = whole_gen - sum(r[1] for r in rows[2:-1])
    rows.insert(-1, ("rest: generic _run loop's own Python (whole - parts)", rest_gen, 0.0))
    gen.sim.close()
    fus.sim.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=4000)
    args = parser.parse_args()
    reg = build_registry()
    case = get_case("simulation-rpm1.6")
    for n in (1, 4):
        print(f"\nN = {n}: us of CPU per physics step (before = generic loop, after = fused loop)")
        print(f"{'item':58s} {'before':>8s} {'after':>8s}")
        for item, before, after in budget(reg, case, n, args.reps):
            print(f"{item:58s} {before:8.2f} {after:8.2f}")


if __name__ == "__main__":
    main()
