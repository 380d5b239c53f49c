"""Plugin sim_mujoco: the MuJoCo dynamics backend (simulator ``mujoco``).

All N environments live in one MuJoCo model and advance with one step. They are isolated by
space: environment i is placed at a horizontal grid offset (``env_spacing_m`` apart, far beyond
the 9 x 9 m fly zone) and the offset is added/removed at the simulator boundary, so callers
see env-local world coordinates. Collision bitmasks drop vehicle-vehicle and platform-ground
pairs. The platform is a heavy, gravity-compensated body on three slide joints whose position
and velocity are prescribed every step: unlike a kinematic (mocap) body, it has a contact
velocity, so friction carries a vehicle that rests on it.

``mujoco`` itself is imported only by :func:`make_simulator`.
"""

from __future__ import annotations

import enum
import numbers
from dataclasses import dataclass
from typing import Any

import landing
from landing.errors import ConfigError, MissingDependencyError
from landing.types import PlatformGeometry, VehicleParams

__all__ = ["MujocoIntegrator", "MujocoConfig", "make_simulator", "landing_register_simulators"]


class MujocoIntegrator(enum.Enum):
    """MuJoCo integrators usable with the split step (RK4 is not: mj_step2 integrates by Euler)."""

    EULER = "Euler"  # semi-implicit Euler, like Gazebo's ODE world of the original
    IMPLICITFAST = "implicitfast"


def _check_range(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> None:
    ok = (low < value if low_open else low <= value) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"sim.mujoco.{name} = {value!r} is out of range {bracket}{low}, {high}]")


@dataclass(frozen=True, kw_only=True)
class MujocoConfig:
    """Settings of the MuJoCo backend.

    Attributes:
        solver_iterations: constraint-solver iteration cap, in [1, 10000]; 100 like the
            original's ODE quick solver.
        integrator: :class:`MujocoIntegrator` or its value string (``"Euler"``,
            ``"implicitfast"``).
        ground_friction: sliding friction coefficient of the ground plane, in [0, 10].
        platform_friction: sliding friction coefficient of the platform top, in [0, 10]; 1.0
            is Gazebo's default mu. Contacts use the ground's / platform's coefficient, not
            the vehicle's.
        contact_timeconst_s: MuJoCo ``solref`` time constant of every contact (s), in
            (0, 1]; must be at least twice the physics step (checked by the factory). 0.02 s
            is MuJoCo's default: a resting Hummingbird sinks about 0.4 mm into the platform.
        contact_dampratio: ``solref`` damping ratio, in (0, 10]; 1 is critical damping (no
            bounce at touchdown).
        env_spacing_m: distance between neighbouring environments on the grid (m), in
            [10, 1000]; must exceed the fly zone plus the platform size so that a vehicle can
            never reach another environment's platform.
        rotor_visuals: add the rotor discs as visual-only geoms (no collision, no mass).
    """

    solver_iterations: int = 100
    integrator: MujocoIntegrator = MujocoIntegrator.EULER
    ground_friction: float = 1.0
    platform_friction: float = 1.0
    contact_timeconst_s: float = 0.02
    contact_dampratio: float = 1.0
    env_spacing_m: float = 30.0
    rotor_visuals: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.integrator, str):
            valid = {i.value.lower(): i for i in MujocoIntegrator}
            choice = valid.get(self.integrator.lower())
            if choice is None:
                raise ConfigError(f"sim.mujoco.integrator = {self.integrator!r} is unknown "
                                  f"(valid: {', '.join(i.value for i in MujocoIntegrator)})")
            object.__setattr__(self, "integrator", choice)  # frozen: normalise once, here
        elif not isinstance(self.integrator, MujocoIntegrator):
            raise ConfigError(f"sim.mujoco.integrator must be one of "
                              f"{', '.join(i.value for i in MujocoIntegrator)}")
        if (isinstance(self.solver_iterations, bool)
                or not isinstance(self.solver_iterations, numbers.Integral)):
            raise ConfigError(f"sim.mujoco.solver_iterations must be an integer, "
                              f"got {self.solver_iterations!r}")
        _check_range("solver_iterations", self.solver_iterations, 1, 10000)
        _check_range("ground_friction", self.ground_friction, 0.0, 10.0)
        _check_range("platform_friction", self.platform_friction, 0.0, 10.0)
        _check_range("contact_timeconst_s", self.contact_timeconst_s, 0.0, 1.0, low_open=True)
        _check_range("contact_dampratio", self.contact_dampratio, 0.0, 10.0, low_open=True)
        _check_range("env_spacing_m", self.env_spacing_m, 10.0, 1000.0)
        if not isinstance(self.rotor_visuals, bool):
            raise ConfigError(f"sim.mujoco.rotor_visuals must be true or false, "
                              f"got {self.rotor_visuals!r}")


def make_simulator(config: MujocoConfig, *, n_envs: int, vehicle: VehicleParams,
                   platform: PlatformGeometry, timestep_s: float = 0.002,
                   gravity_m_s2: float = 9.8, seed: int = 0, **_ignored: Any):
    """Build the batched MuJoCo simulator.

    Args:
        config: backend settings.
        n_envs: number of environments N (>= 1).
        vehicle: vehicle mass, inertia, collision box and rotor layout.
        platform: platform box geometry and mass.
        timestep_s: physics step (s, > 0).
        gravity_m_s2: gravity magnitude along world -z.
        seed: unused (the simulation is deterministic).

    Returns:
        A :class:`landing.Simulator` with ``features == {"contact", "contact_force", "mass-properties", "state"}``.

    Raises:
        ConfigError: bad ``n_envs``, ``timestep_s`` or a contact time constant below 2 steps.
        MissingDependencyError: ``mujoco`` is not installed.
    """
    del seed  # nothing random in the physics
    n_envs = landing.check_simulator_context("mujoco", n_envs, timestep_s, gravity_m_s2)
    if config.contact_timeconst_s < 2 * timestep_s:
        # MuJoCo would silently raise it to 2 steps; make the user choose.
        raise ConfigError(f"sim.mujoco.contact_timeconst_s = {config.contact_timeconst_s} must be "
                          f">= 2 * timestep_s = {2 * timestep_s}")
    try:
        import mujoco
    except ImportError as exc:
        raise MissingDependencyError("simulator 'mujoco' is not installed: reinstall landing "
                                     "(pip install landing installs MuJoCo)") from exc

    from ._mjcf import build_mjcf, grid_offsets
    from ._simulator import MujocoSimulator

    offsets = grid_offsets(n_envs, config.env_spacing_m)
    xml = build_mjcf(config, n_envs=n_envs, vehicle=vehicle, platform=platform,
                     timestep_s=float(timestep_s), gravity_m_s2=float(gravity_m_s2),
                     offsets_m=offsets)
    model = mujoco.MjModel.from_xml_string(xml)
    return MujocoSimulator(mujoco, model, n_envs=n_envs, timestep_s=float(timestep_s),
                           offsets_m=offsets)


@landing.hookimpl
def landing_register_simulators(register) -> None:
    register("mujoco", MujocoConfig, make_simulator,
             summary="MuJoCo rigid-body physics, all environments in one model, with contact",
             features=("contact", "contact_force", "mass-properties", "state"),
             requires={"mujoco": "landing"})
