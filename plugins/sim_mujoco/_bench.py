"""Steps per second of the MuJoCo backend (not a test): ``python -m landing.plugins.sim_mujoco._bench``.

Vehicles hover over their platforms (thrust = weight) while the platforms move at 1 m/s, so
the numbers include writing the platform state, rotating the wrench and reading the state,
i.e. the per-step work of the training loop minus the controller.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import landing
from landing.registry import build_registry
from landing.types import BodyWrench, PlatformState, VehicleState


def bench(n_envs: int, steps: int, *, resting: bool = False) -> float:
    """Environment-steps per second (N * steps / wall time) for ``n_envs`` environments."""
    sim = build_registry().build("simulator", "mujoco", n_envs=n_envs, vehicle=landing.HUMMINGBIRD,
                                 platform=landing.PlatformGeometry(), timestep_s=0.002,
                                 gravity_m_s2=9.8, seed=0)
    v = landing.HUMMINGBIRD
    z = 0.305 + v.collision_bottom_m - (0.0003 if resting else -1.0)
    sim.reset(np.ones(n_envs, bool), VehicleState.at_rest(np.tile([0.0, 0.0, z], (n_envs, 1))),
              PlatformState(np.zeros((n_envs, 3)), np.zeros((n_envs, 3)), np.zeros((n_envs, 3))))
    force = np.zeros((n_envs, 3))
    force[:, 2] = 0.0 if resting else v.mass_kg * 9.8
    wrench = BodyWrench(np.zeros((n_envs, 4, 3)), np.zeros((n_envs, 3)), force, np.zeros((n_envs, 3)))
    vel = np.tile([1.0, 0.0, 0.0], (n_envs, 1))
    pos = np.zeros((n_envs, 3))
    plat = PlatformState(pos, vel, np.zeros((n_envs, 3)))
    t0 = time.perf_counter()
    for k in range(steps):
        pos[:, 0] = k * 0.002
        sim.step(wrench, plat)
        sim.vehicle_state()
        sim.contacts()
    elapsed = time.perf_counter() - t0
    sim.close()
    return n_envs * steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    for resting in (False, True):
        for n in (1, 64):
            sps = bench(n, args.steps if n == 1 else max(args.steps // 16, 100), resting=resting)
            label = "resting on platform" if resting else "hovering"
            print(f"N={n:3d} {label:20s}: {sps:12,.0f} env-steps/s  ({sps / n:10,.0f} steps/s)")


if __name__ == "__main__":
    main()
