"""State types and component Protocols: the shapes, units and frames every plugin shares.

Conventions (docs/ARCHITECTURE.md): world frame ENU with z up, body frame FLU, SI units, radians,
quaternions (w, x, y, z) rotating body to world. Every array has a leading batch axis N (one
row per environment). Relative quantities are platform minus vehicle, rotated into the
stability frame (the vehicle's yaw only).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import ConfigError

__all__ = [
    "VehicleParams",
    "PlatformGeometry",
    "VehicleState",
    "PlatformState",
    "MAX_DECK_TILT_DEG",
    "deck_tilt_deg",
    "check_deck_tilt",
    "BodyWrench",
    "RelativeState",
    "Setpoints",
    "Simulator",
    "ContactForces",
    "PlatformMotion",
    "Discretizer",
    "Agent",
    "Controller",
    "VehicleIO",
    "FlightController",
    "HUMMINGBIRD",
    "check_simulator_context",
]


@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """A "+" quadrotor. Defaults are the RotorS Hummingbird (METHOD.md section 9).

    Rotor i sits at angle ``rotor_angles_rad[i]`` from body +x at ``arm_length_m``, spins with
    ``rotor_directions[i]`` (+1 counter-clockwise, -1 clockwise, seen from above).
    """

    mass_kg: float = 0.716
    inertia_kg_m2: tuple[float, float, float] = (0.007, 0.007, 0.012)
    arm_length_m: float = 0.17
    rotor_hub_height_m: float = 0.01
    rotor_radius_m: float = 0.1
    rotor_angles_rad: tuple[float, ...] = (0.0, np.pi / 2, np.pi, -np.pi / 2)
    rotor_directions: tuple[int, ...] = (-1, 1, -1, 1)
    rotor_force_constant_n_s2: float = 8.54858e-06
    rotor_moment_constant_m: float = 0.016
    motor_time_constant_up_s: float = 0.0125
    motor_time_constant_down_s: float = 0.025
    max_rotor_speed_rad_s: float = 838.0
    rotor_drag_coefficient: float = 8.06428e-05
    rolling_moment_coefficient: float = 1e-06
    collision_box_m: tuple[float, float, float] = (0.1, 0.1, 0.12)
    body_drag_coefficients_n_s2_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        def bad(key: str, rule: str) -> ConfigError:
            return ConfigError(f"vehicle body: {key} = {getattr(self, key)!r} is invalid; it must be {rule}")

        def number(v: Any) -> bool:
            return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)

        for key in ("mass_kg", "arm_length_m", "rotor_radius_m", "rotor_force_constant_n_s2",
                    "motor_time_constant_up_s", "motor_time_constant_down_s", "max_rotor_speed_rad_s"):
            if not (number(getattr(self, key)) and getattr(self, key) > 0):
                raise bad(key, "a finite number > 0")
        for key in ("rotor_moment_constant_m", "rotor_drag_coefficient", "rolling_moment_coefficient"):
            if not (number(getattr(self, key)) and getattr(self, key) >= 0):
                raise bad(key, "a finite number >= 0")
        if not number(self.rotor_hub_height_m):
            raise bad("rotor_hub_height_m", "a finite number")
        for key, low in (("inertia_kg_m2", 0.0), ("collision_box_m", 0.0), ("body_drag_coefficients_n_s2_m2", None)):
            v = getattr(self, key)
            if not (isinstance(v, (tuple, list)) and len(v) == 3 and all(number(x) for x in v)):
                raise bad(key, "three finite numbers (x, y, z)")
            if low is not None and not all(x > low for x in v):
                raise bad(key, "three numbers > 0")
            if low is None and not all(x >= 0 for x in v):
                raise bad(key, "three numbers >= 0")
        n = len(self.rotor_angles_rad) if isinstance(self.rotor_angles_rad, (tuple, list)) else 0
        if n < 3 or not all(number(a) for a in self.rotor_angles_rad):
            raise bad("rotor_angles_rad", "a list of at least 3 finite angles (one per rotor)")
        dirs = self.rotor_directions
        if not (isinstance(dirs, (tuple, list)) and len(dirs) == n and all(d in (-1, 1) for d in dirs)):
            raise bad("rotor_directions", f"a list of {n} values +1 or -1 (one per rotor angle)")
        if sum(dirs) != 0:
            raise bad("rotor_directions", "balanced: as many +1 (counter-clockwise) as -1 rotors, or yaw is uncontrollable")
        hover_ratio = n * self.rotor_force_constant_n_s2 * self.max_rotor_speed_rad_s ** 2 / (self.mass_kg * 9.81)
        if hover_ratio <= 1.05:
            raise ConfigError(f"vehicle body: thrust-to-weight ratio {hover_ratio:.2f} (n_rotors * "
                              f"rotor_force_constant_n_s2 * max_rotor_speed_rad_s^2 / (mass_kg g)) must exceed 1.05 "
                              f"to hover with margin; raise max_rotor_speed_rad_s or rotor_force_constant_n_s2, or "
                              f"lower mass_kg")

    @property
    def thrust_to_weight(self) -> float:
        """Maximum total thrust over weight (g = 9.81)."""
        n = len(self.rotor_angles_rad)
        return n * self.rotor_force_constant_n_s2 * self.max_rotor_speed_rad_s ** 2 / (self.mass_kg * 9.81)

    @property
    def rotor_positions_body_m(self) -> np.ndarray:
        """(4, 3) rotor hub positions in the body frame (FLU), metres."""
        a = np.asarray(self.rotor_angles_rad)
        return np.stack(
            [self.arm_length_m * np.cos(a), self.arm_length_m * np.sin(a),
             np.full_like(a, self.rotor_hub_height_m)], axis=1)

    @property
    def collision_bottom_m(self) -> float:
        """Distance from the body origin down to the bottom of the collision box."""
        return self.collision_box_m[2] / 2

    @property
    def footprint_radius_m(self) -> float:
        """Horizontal reach of the rotor discs from the body centre."""
        return self.arm_length_m + self.rotor_radius_m


HUMMINGBIRD = VehicleParams()


@dataclass(frozen=True, kw_only=True)
class PlatformGeometry:
    """A box platform standing on the ground; its origin is on the ground under its centre."""

    size_xy_m: float = 1.0
    top_height_m: float = 0.305
    mass_kg: float = 10.0


@dataclass
class VehicleState:
    """Rigid-body state of N vehicles.

    Attributes:
        position_m: (N, 3) body origin in the world frame (ENU).
        quaternion_wxyz: (N, 4) body-to-world rotation, w first.
        velocity_m_s: (N, 3) linear velocity in the world frame.
        angular_velocity_rad_s: (N, 3) angular velocity in the body frame (FLU).
    """

    position_m: np.ndarray
    quaternion_wxyz: np.ndarray
    velocity_m_s: np.ndarray
    angular_velocity_rad_s: np.ndarray

    @classmethod
    def at_rest(cls, position_m: np.ndarray, yaw_rad: np.ndarray | float = 0.0) -> VehicleState:
        position_m = np.atleast_2d(np.asarray(position_m, dtype=float))
        n = position_m.shape[0]
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
        quat = np.zeros((n, 4))
        quat[:, 0] = np.cos(yaw / 2)
        quat[:, 3] = np.sin(yaw / 2)
        return cls(position_m.copy(), quat, np.zeros((n, 3)), np.zeros((n, 3)))

    def copy(self) -> VehicleState:
        return VehicleState(self.position_m.copy(), self.quaternion_wxyz.copy(),
                            self.velocity_m_s.copy(), self.angular_velocity_rad_s.copy())


#: The largest deck tilt (angle between the deck's normal and world z) the simulators' contacts are
#: tested for (tests/test_deck_contact.py drops vehicles on decks tilted up to it in every
#: simulator). A PlatformState beyond it is refused by the simulators and the loop; motion configs
#: validate against the same constant.
MAX_DECK_TILT_DEG = 30.0


def deck_tilt_deg(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """(N,) the tilt of decks with (N, 4) deck-to-world rotations: the angle, in degrees, between
    the deck's normal and world z (yaw does not count)."""
    q = np.asarray(quaternion_wxyz, dtype=float)
    norm2 = np.sum(q * q, axis=-1)
    # the world z component of R @ [0, 0, 1] for a unit quaternion: 1 - 2 (x^2 + y^2)
    nz = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2) / np.where(norm2 > 0.0, norm2, 1.0)
    return np.degrees(np.arccos(np.clip(nz, -1.0, 1.0)))


def check_deck_tilt(platform: PlatformState, *, where: str = "the simulator") -> None:
    """Raise ConfigError (one line, naming the limit) when a deck tilts beyond MAX_DECK_TILT_DEG."""
    if platform.quaternion_wxyz is None:
        return
    tilt = deck_tilt_deg(platform.quaternion_wxyz)
    worst = float(np.max(tilt)) if tilt.size else 0.0
    if not worst <= MAX_DECK_TILT_DEG + 1e-9:  # rounding of a deck at the limit; also catches NaN
        raise ConfigError(
            f"deck tilt {worst:.1f} deg reached {where}: the simulators' contacts are tested up to "
            f"MAX_DECK_TILT_DEG = {MAX_DECK_TILT_DEG:g} deg; reduce the motion's roll/pitch amplitude"
        )


@dataclass
class PlatformState:
    """Kinematic state of N platforms: (N, 3) arrays, world frame (ENU), origin on the ground.

    Attributes:
        position_m, velocity_m_s, acceleration_m_s2: (N, 3) the platform origin (the centre of
            its base; the deck's top is ``PlatformGeometry.top_height_m`` above it along the
            deck's normal).
        quaternion_wxyz: (N, 4) deck-to-world rotation, w first; ``None`` for a level deck (the
            identity: every motion that only translates leaves it out).
        angular_velocity_rad_s: (N, 3) the deck's angular velocity in the world frame; ``None``
            when the deck does not rotate.
    """

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    quaternion_wxyz: np.ndarray | None = None
    angular_velocity_rad_s: np.ndarray | None = None

    @property
    def level(self) -> bool:
        """True when the deck neither tilts nor rotates (no attitude given)."""
        return self.quaternion_wxyz is None and self.angular_velocity_rad_s is None

    def attitude_wxyz(self) -> np.ndarray:
        """(N, 4) the deck-to-world rotation, the identity rows for a level deck."""
        if self.quaternion_wxyz is not None:
            return self.quaternion_wxyz
        q = np.zeros((self.position_m.shape[0], 4))
        q[:, 0] = 1.0
        return q

    def angular_velocity(self) -> np.ndarray:
        """(N, 3) the deck's world-frame angular velocity, zeros when it does not rotate."""
        if self.angular_velocity_rad_s is not None:
            return self.angular_velocity_rad_s
        return np.zeros_like(self.position_m)


@dataclass
class BodyWrench:
    """What the flight-controller emulation asks a simulator to apply during one physics step.

    Attributes:
        rotor_forces_body_n: (N, 4, 3) force of each rotor at its hub (``VehicleParams.
            rotor_positions_body_m``), body frame: thrust along +z plus rotor drag in x, y.
        rotor_torques_body_nm: (N, 3) pure torques (rotor drag torque about z, rolling moments).
        force_body_n: (N, 3) the sum of the rotor forces (the same wrench reduced to the body origin).
        torque_body_nm: (N, 3) total torque about the body origin (moments of the rotor forces plus
            the pure torques). A simulator applies either the per-rotor form or this reduced form.
        force_world_n, torque_world_nm: (N, 3) the reduced form rotated into the world frame (at
            the body origin), for engines that take world-frame wrenches (MuJoCo xfrc_applied).
    """

    rotor_forces_body_n: np.ndarray
    rotor_torques_body_nm: np.ndarray
    force_body_n: np.ndarray
    torque_body_nm: np.ndarray
    force_world_n: np.ndarray | None = None
    torque_world_nm: np.ndarray | None = None


@dataclass
class RelativeState:
    """What the observer reports at 100 Hz: platform minus vehicle in the stability frame.

    Attributes:
        position_m, velocity_m_s, acceleration_m_s2: (N, 3); acceleration is the 0.3 Hz
            low-pass of the differentiated relative velocity.
        yaw_rad: (N,) relative yaw (vehicle yaw minus platform yaw).
        time_s: (N,) time stamp of the sample.
        deck_velocity_normal_m_s: (N,) a tilted deck's relative velocity along its normal,
            deck (its material point under the vehicle) minus vehicle, positive when the
            vehicle closes on the deck; None while every deck sampled so far was level.
        deck_roll_rad, deck_pitch_rad: (N,) the deck's attitude seen from the stability frame
            (ZYX Euler angles of yaw^-1 * deck); None as above. Delivered with the same drops
            and latency as the rest of the sample; velocity noise reaches the normal velocity
            where the observer adds it to the vertical axis (``noise_vertical``).
        deck_heave_m_s: (N,) the deck's own vertical velocity (world frame, up positive: its
            heave, as a ship's motion reference unit reports it); None as above, with the same
            drops, latency and vertical velocity noise.
    """

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    yaw_rad: np.ndarray
    time_s: np.ndarray
    deck_velocity_normal_m_s: np.ndarray | None = None
    deck_roll_rad: np.ndarray | None = None
    deck_pitch_rad: np.ndarray | None = None
    deck_heave_m_s: np.ndarray | None = None


@dataclass
class Setpoints:
    """Set-points the controller or agent hands to the flight-controller emulation. (N,) each.

    roll_rad, pitch_rad: attitude (RotorS convention R = Rz(yaw) Rx(roll) Ry(pitch)).
    v_z_m_s: vertical velocity relative to the platform (positive up).
    yaw_rel_rad: relative yaw to hold.

    thrust_n: optional (N,) total thrust; where given and finite it replaces the output of the
        vertical-velocity PID (controllers with their own vertical loop, e.g. the cascaded PI).
    yaw_rate_rad_s: optional (N,) body yaw-rate command; where given and finite it replaces the
        output of the yaw PID (an autopilot fed raw attitude targets, e.g. the MAVLink SITL).
    """

    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    v_z_m_s: np.ndarray
    yaw_rel_rad: np.ndarray
    thrust_n: np.ndarray | None = None
    yaw_rate_rad_s: np.ndarray | None = None

    @classmethod
    def hold(cls, n: int, v_z_m_s: float = -0.1, yaw_rel_rad: float = 0.0) -> Setpoints:
        return cls(np.zeros(n), np.zeros(n), np.full(n, float(v_z_m_s)), np.full(n, float(yaw_rel_rad)))


# --------------------------------------------------------------------------- Protocols


@runtime_checkable
class Simulator(Protocol):
    """Rigid-body physics of N vehicles and N platforms (a dynamics backend).

    Built by the factory registered with ``landing_register_simulators``, called as
    ``factory(config, n_envs=N, vehicle=VehicleParams, platform=PlatformGeometry,
    timestep_s=float, gravity_m_s2=float, seed=int)``. The simulator knows nothing of control:
    the core computes rotor forces and torques and the simulator integrates them.

    Attributes:
        n_envs: N, fixed at construction.
        timestep_s: physics step.
        features: optional capabilities, e.g. ``{"contact", "wind"}``.
    """

    n_envs: int
    timestep_s: float
    features: frozenset[str]

    def reset(self, mask: np.ndarray, vehicle: VehicleState, platform: PlatformState) -> None:
        """Place the environments where ``mask`` (N,) is True at the given states (rows of N)."""

    def step(self, wrench: BodyWrench, platform: PlatformState) -> None:
        """Advance all N environments by ``timestep_s``.

        ``wrench`` is held constant over the step; ``platform`` is the prescribed platform
        state at the start of the step, which the platform body must follow (and carry a
        vehicle resting on it), tilted and turning when it has an attitude (refused beyond
        :data:`MAX_DECK_TILT_DEG`).
        """

    def vehicle_state(self) -> VehicleState:
        """Current vehicle states. Arrays may be views, valid until the next call to step."""

    def contacts(self) -> np.ndarray:
        """(N,) bool: vehicle touches its platform now (engine contact; all False if unsupported).

        Optional, with the feature ``contact_force``: ``contact_forces() -> (N,) float``, the
        normal force (N, >= 0) of platform i on vehicle i during the last step (not part of
        this Protocol, so simulators without it still satisfy it; see
        :class:`ContactForces` and docs/PLUGINS.md)."""

    def close(self) -> None:
        """Release engine resources."""


@runtime_checkable
class ContactForces(Protocol):
    """The optional part of a :class:`Simulator` with the feature ``contact_force``."""

    def contact_forces(self) -> np.ndarray:
        """(N,) normal force (N, >= 0) of platform i on vehicle i during the last step; 0 out of contact."""


@runtime_checkable
class PlatformMotion(Protocol):
    """Analytic platform trajectory: ``state(t_s)`` for (N,) times gives a PlatformState."""

    def state(self, t_s: np.ndarray) -> PlatformState:
        """Position, velocity and acceleration at times ``t_s`` (N,), world frame."""


@runtime_checkable
class Discretizer(Protocol):
    """Maps normalised observations to discrete states (the paper's curriculum discretization)."""

    n_steps: int
    state_shape: tuple[int, ...]

    def discretize(self, p: np.ndarray, v: np.ndarray, a: np.ndarray, pitch_index: np.ndarray,
                   latest_step: int) -> np.ndarray:
        """(N,) normalised p, v, a and setpoint index -> (N, 5) int states (c, p_d, v_d, a_d, i_theta)."""


@runtime_checkable
class Agent(Protocol):
    """A learner over discrete states with discrete actions."""

    def act(self, states: np.ndarray, epsilon: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(N, 5) states -> (N,) actions; epsilon-greedy."""

    def update(self, states: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
               next_states: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> None:
        """Learn from a batch of transitions; rows with ``mask`` False are ignored."""

    def save(self, path: Any) -> None: ...

    def state_dict(self) -> dict[str, Any]: ...


@runtime_checkable
class Controller(Protocol):
    """Does not learn: relative state -> set-points, for N environments."""

    rate_hz: float

    def reset(self, mask: np.ndarray) -> None:
        """Clear internal state (integrators, filters) of the masked environments."""

    def __call__(self, rel: RelativeState, setpoints: Setpoints) -> Setpoints:
        """Return new set-points given the latest observation and the current set-points."""


@runtime_checkable
class VehicleIO(Protocol):
    """Where set-points go and states come from: a simulated vehicle or a real one."""

    def read(self) -> tuple[VehicleState, PlatformState, float]:
        """Latest vehicle state, platform state and their time stamp (s)."""

    def write(self, setpoints: Setpoints) -> None:
        """Send set-points to the vehicle."""

    def close(self) -> None: ...


@runtime_checkable
class FlightController(Protocol):
    """Attitude, thrust and yaw-rate set-points + vehicle state -> rotor forces, at the physics rate.

    Built by the factory registered with ``landing_register_flight_controllers``. It sits below
    the core's v_z and yaw PIDs (:class:`landing.vehicle.stack.FlightStack`) and above the simulator;
    its rotor commands go through the core's rotor model (:class:`landing.vehicle.flight.RotorModel`:
    motor lag, thrust, drag torque, rotor drag, rolling moment), so two flight controllers differ
    only in their control law.

    Attributes:
        n_envs: N, fixed at construction.
        timestep_s: the physics step it is called at.
        rotor_speed: (N, n_rotors) current rotor speeds, rad/s (the rotor model's state).
    """

    n_envs: int
    timestep_s: float
    rotor_speed: np.ndarray

    def reset(self, mask: np.ndarray) -> None:
        """Start the masked vehicles (N,) bool at hover: rotors at hover speed, internal
        state (integrators, filters) cleared, ready to hold the vehicle level."""

    def step(self, state: VehicleState, command: np.ndarray,
             air_velocity_m_s: np.ndarray | None = None) -> BodyWrench:
        """One physics step for all N vehicles.

        Args:
            state: the vehicles now (world ENU, body FLU, quaternions w, x, y, z).
            command: (N, 4) columns roll_ref, pitch_ref (rad; RotorS convention R = Rz(yaw)
                Rx(roll) Ry(pitch)), yaw_rate_cmd (rad/s, body z), thrust_cmd (total, N).
            air_velocity_m_s: (N, 3) velocity relative to the air, world frame (None: the
                ground velocity, no wind); rotor drag and rolling moments use it.

        Returns:
            The wrench to apply during this step (arrays may be reused by the next call).
        """

    def close(self) -> None:
        """Release resources (subprocesses, sockets)."""


def check_simulator_context(name: str, n_envs: Any, timestep_s: Any, gravity_m_s2: Any) -> int:
    """Validate the context every simulator factory receives; returns ``n_envs`` as an int.

    Raises:
        ConfigError: ``n_envs`` is not an integer >= 1, or ``timestep_s`` / ``gravity_m_s2`` is
            not a finite number > 0 (the message names the simulator and the argument).
    """
    if isinstance(n_envs, bool) or not isinstance(n_envs, numbers.Integral) or n_envs < 1:
        raise ConfigError(f"simulator {name}: n_envs must be an integer >= 1, got {n_envs!r}")
    for key, value in (("timestep_s", timestep_s), ("gravity_m_s2", gravity_m_s2)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
                or value <= 0:
            raise ConfigError(f"simulator {name}: {key} must be a finite number > 0, got {value!r}")
    return int(n_envs)
