"""The plugin contract: one registration hook per component kind.

Every hook is called exactly once per registry build, with a ``register`` callable:

    register(name: str, config_type: type, factory: Callable[..., Component], *,
             summary: str = "", features: Iterable[str] = (), requires: Mapping[str, str] = {})

``requires`` maps the modules the factory imports that may be missing to what installs them
(``{"pybullet": "landing[pybullet]"}``): ``landing plugins`` shows what is not installed, a
simulator matrix leaves such a component out by default, and asking for it explicitly is a
one-line :class:`landing.MissingDependencyError` naming the install (found without importing).
``features`` names optional capabilities (simulators: ``contact``, ``contact_force``, ``wind``) so that a request
for a missing one can name the components that have it. ``name`` is the short user-facing component name (``mujoco``, ``dq``); ``config_type`` is a
frozen, keyword-only dataclass whose defaults are documented and whose field names carry units;
``factory(config, **context)`` builds the component. What ``context`` holds is documented per
kind below; a factory must accept (and may ignore) keywords it does not use, so that hooks can
grow by adding arguments only. Import heavy backends (mujoco, pybullet, jsbsim, pymavlink)
inside the factory, never at module level.
"""

from __future__ import annotations

from typing import Callable

import pluggy

PROJECT = "landing"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

Register = Callable[..., None]

__all__ = ["PROJECT", "hookspec", "hookimpl", "KINDS"]


@hookspec
def landing_register_simulators(register: Register) -> None:
    """Register dynamics backends (simulators).

    Factory context: ``n_envs`` (int >= 1), ``vehicle`` (:class:`landing.VehicleParams`),
    ``platform`` (:class:`landing.PlatformGeometry`), ``timestep_s`` (physics step, s),
    ``gravity_m_s2`` (magnitude, acting along world -z), ``seed`` (int).
    Returns a :class:`landing.Simulator`: N vehicles and N platforms in the world frame ENU,
    rotor forces in the body frame FLU, quaternions (w, x, y, z).

    Features: ``contact`` (the engine reports vehicle-platform contact through ``contacts()``
    and carries a landed vehicle); ``contact_force`` (``contact_forces()`` gives the (N,)
    normal force in N of platform i on vehicle i during the last step, 0 out of contact; a
    ``compiled_step`` simulator also hands it out as ``CompiledStep.contact_force_n``);
    ``wind`` (the config dataclass has ``wind: bool`` and ``wind_speed_m_s: float``, and the
    simulated air moves the vehicle). Without ``contact`` the core takes the geometric
    touchdown test as the first contact; without ``contact_force`` the peak force and impulse
    of a touchdown are missing (docs/PLUGINS.md).

    A :class:`landing.PlatformState` with an attitude (``quaternion_wxyz``, deck to world, and
    ``angular_velocity_rad_s``, world frame) tilts and turns the platform about its origin: the
    simulator poses its platform so that contacts happen on the tilted top and a resting vehicle
    is carried with ``v_o + omega x r``, and refuses a tilt beyond ``landing.MAX_DECK_TILT_DEG``
    (``landing.check_deck_tilt``). docs/PLUGINS.md, "a tilted, heaving, rotating deck".
    """


@hookspec
def landing_register_platform_motions(register: Register) -> None:
    """Register platform motions.

    Factory context: ``n_envs`` (int), ``case`` (:class:`landing.TrainingCase`), ``rng``
    (numpy Generator, for a random phase), ``registry`` (the :class:`landing.registry.Registry`
    building it, so a motion can compose another registered one, e.g. a deck on a horizontal
    motion). Returns a :class:`landing.PlatformMotion` whose ``state(t_s)`` gives analytic
    position (m), velocity (m/s) and acceleration (m/s^2) of the platform origin in the world
    frame, (..., N, 3) each, for (..., N) times; a 6-DoF motion also gives ``quaternion_wxyz``
    (..., N, 4), deck to world, and ``angular_velocity_rad_s`` (..., N, 3), world frame, equal
    to 2 dq/dt q* (docs/PLUGINS.md, "Platform motions"). It may expose ``reset(mask, rng)`` to
    redraw per-episode randomness (the phase) of the masked environments only, and
    ``randomizable`` / ``param(key)`` / ``set_params(mask, **values)`` (and optionally
    ``check_param(key, low, high)``) for per-episode draws of its config keys.
    """


@hookspec
def landing_register_discretizers(register: Register) -> None:
    """Register discretizers.

    Factory context: ``case`` (:class:`landing.TrainingCase`). Returns a
    :class:`landing.Discretizer` mapping normalised observations (p, v, a in [-1, 1], the
    set-point index) to integer state tuples; ``state_shape`` is the Q-table shape without the
    action axis.
    """


@hookspec
def landing_register_agents(register: Register) -> None:
    """Register learning agents.

    Factory context: ``case`` (:class:`landing.TrainingCase`), ``discretizer``
    (:class:`landing.Discretizer`), ``seed`` (int). Returns an :class:`landing.Agent`. The
    agent's module may also expose ``load(path)`` through the registered entry as
    ``factory.load``.
    """


@hookspec
def landing_register_controllers(register: Register) -> None:
    """Register controllers (no learning).

    Factory context: ``case`` (:class:`landing.TrainingCase`), ``n_envs`` (int). Returns a
    :class:`landing.Controller` mapping the relative state (stability frame, platform minus
    vehicle) to set-points (roll, pitch in rad; v_z in m/s; relative yaw in rad), called at
    its ``rate_hz``.
    """


@hookspec
def landing_register_vehicle_ios(register: Register) -> None:
    """Register vehicle I/O back-ends (where set-points go and states come from).

    Factory context: ``case`` (:class:`landing.TrainingCase`), ``registry`` (to build a
    simulator behind a simulated vehicle), ``vehicle`` (:class:`landing.VehicleParams`),
    ``platform`` (:class:`landing.PlatformGeometry`), plus back-end specific keywords
    (``connect`` URL for MAVLink). Returns a :class:`landing.VehicleIO` (``landing deploy``
    uses the richer ``landing.deploy.DeployIO``: link health and safe actions too).
    """


@hookspec
def landing_register_vehicles(register: Register) -> None:
    """Register airframes (vehicle bodies) as :class:`landing.VehicleParams` presets.

    Call ``register(name, landing.VehicleParams, factory, summary=...)`` where
    ``factory(config, **context)`` returns the preset's :class:`landing.VehicleParams` (the
    ``config`` argument is ignored; overrides are applied by the core). ``[vehicle.body]
    preset = NAME`` selects it; every field can then be overridden or scaled there. Units
    are SI (kg, kg m^2, m, rad/s, N s^2); cite the parameter source in the summary or docstring.
    """


@hookspec
def landing_register_commands(register: Register) -> None:
    """Add commands to the ``landing`` CLI.

    Call ``register(command)`` with a ``click.Command`` (its name is the sub-command's name,
    e.g. ``sitl``). Called once per registry build; a name that a core command or another
    plugin already uses is an error. Import heavy dependencies inside the command's callback.
    """


# --------------------------------------------------------------------- flight controllers


@hookspec
def landing_register_flight_controllers(register: Register) -> None:
    """Register flight controllers: set-points + vehicle state -> rotor forces, physics rate.

    Factory context: ``n_envs`` (int >= 1), ``vehicle`` (:class:`landing.VehicleParams`, what
    the flight controller believes it flies), ``true_vehicle`` (the body whose rotors fly: the
    rotor model's constants; default ``vehicle``), ``timestep_s`` (physics step, s),
    ``gravity_m_s2`` (magnitude), ``seed`` (int), ``true_vehicle`` (the body the physics flies
    when it differs from ``vehicle``: the rotor model uses it), ``workdir`` (a :class:`pathlib.Path` the
    component may keep files in, e.g. firmware settings, or None: choose a temporary folder).
    Returns a :class:`landing.FlightController`. The core's v_z and yaw PIDs stay above it;
    each physics step it gets the command (roll_ref, pitch_ref in rad, yaw_rate_cmd in rad/s,
    thrust_cmd in N), the vehicle state and the air-relative velocity, and returns the
    :class:`landing.BodyWrench`, computed through the core's rotor model
    (:class:`landing.vehicle.flight.RotorModel`) so that the rotor physics is the same for every one.
    Check a new one with :func:`landing.testing.check_flight_controller`.
    """


KINDS: dict[str, str] = {
    "simulator": "landing_register_simulators",
    "platform_motion": "landing_register_platform_motions",
    "discretizer": "landing_register_discretizers",
    "agent": "landing_register_agents",
    "controller": "landing_register_controllers",
    "vehicle_io": "landing_register_vehicle_ios",
    "vehicle": "landing_register_vehicles",
    "flight_controller": "landing_register_flight_controllers",
}
