"""Simulated env-steps per wall second on a level deck and on a tilted one, same machine, same run.

    python bench/deck_speed.py [--envs 1,32] [--intervals 200] [--sim mujoco]

N vehicles hover-descend (the v_z hold set-point) for ``--intervals`` agent intervals at 20 Hz
(25 physics steps of 2 ms each) over a level deck at ground height, then over a deck tilted
10 degrees about x (a PlatformState with an attitude): the cost of carrying the deck's attitude
through the loop (MuJoCo: compiled physics, sensing ticks in Python; other engines: the generic loop).
"""

from __future__ import annotations

import argparse
import math
import time

import landing
import numpy as np
from landing.registry import build_registry
from landing.types import PlatformState, Setpoints
from landing.vehicle.simulated import SimulatedVehicle


class _Deck:
    def __init__(self, tilt_deg: float) -> None:
        h = math.radians(tilt_deg) / 2
        self.q = None if tilt_deg == 0 else np.array([math.cos(h), math.sin(h), 0.0, 0.0])

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)
        z = np.zeros(t.shape + (3,))
        if self.q is None:
            return PlatformState(z, z.copy(), z.copy())
        return PlatformState(z, z.copy(), z.copy(), np.broadcast_to(self.q, t.shape + (4,)).copy(), z.copy())


def rate(sim_name: str, n: int, tilt_deg: float, intervals: int) -> float:
    reg = build_registry()
    geometry = landing.PlatformGeometry()
    sim = reg.build("simulator", sim_name, None, n_envs=n, vehicle=landing.HUMMINGBIRD, platform=geometry,
                    timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    veh = SimulatedVehicle(sim, _Deck(tilt_deg), vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=20.0)
    veh.reset(np.ones(n, bool), np.tile([0.0, 0.0, 3.0], (n, 1)))
    sp = Setpoints.hold(n)
    veh.advance(sp)  # compile
    t0 = time.perf_counter()
    for _ in range(intervals):
        veh.advance(sp)
    wall = time.perf_counter() - t0
    sim.close()
    return intervals * 25 * n / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="1,32")
    ap.add_argument("--intervals", type=int, default=200)
    ap.add_argument("--sim", default="mujoco")
    args = ap.parse_args()
    print(f"{'N':>4} {'level env-steps/s':>18} {'tilted env-steps/s':>19} {'ratio':>6}")
    for n in (int(x) for x in args.envs.split(",")):
        level, tilted = rate(args.sim, n, 0.0, args.intervals), rate(args.sim, n, 10.0, args.intervals)
        print(f"{n:>4} {level:>18.0f} {tilted:>19.0f} {level / tilted:>6.1f}")


if __name__ == "__main__":
    main()
