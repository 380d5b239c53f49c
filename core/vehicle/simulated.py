"""The simulated vehicle: simulator + platform motion + v_z/yaw PIDs + flight controller + observer.

One class drives every simulator with the same timing (METHOD.md 7.6): physics at
``1 / timestep_s`` (500 Hz), the flight controller (default: the RotorS emulation) and the
rotor model at the physics rate,
sensing, the v_z and yaw PIDs and the touchdown test at ``sensing_rate_hz`` (100 Hz), and the
agent or controller at its own rate. All N environments advance together, one agent interval
per :meth:`SimulatedVehicle.advance` call; each keeps its own episode clock.

The touchdown test (:mod:`.touchdown`, METHOD.md A13) runs at every sensing tick and latches
the state of the first touchdown for the success test and the metrics; a simulator with contact
physics reports its own contact too, so the two can be compared. A simulator that hands out its
step as C functions runs whole agent intervals in the compiled fused loop (:mod:`.fastpath`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..deck import floor_drop_m, vehicle_in_deck_frame
from ..errors import ConfigError
from .contact import DISARM_THRUST_N, ContactRecord, LandDetectorConfig, idle_thrust_n
from ..types import (
    FlightController,
    PlatformGeometry,
    PlatformState,
    RelativeState,
    Setpoints,
    Simulator,
    VehicleParams,
    VehicleState,
    check_deck_tilt,
)
from .body import BodySpec
from .disturbance import DisturbanceConfig, add_disturbance, add_ground_effect
from .estimator import Estimator, SensingConfig
from .flight import FlightControllerConfig, RotorsConfig
from .observer import Observer, ObserverConfig, deck_observation, relative_state
from .stack import FlightStack, build_flight_controller
from .touchdown import Touchdown, touchdown_test
from .wind import Wind

__all__ = ["VehicleConfig", "SimulatedVehicle"]


@dataclass(frozen=True, kw_only=True)
class VehicleConfig:
    """Timing and low-level stack of the simulated vehicle.

    Attributes:
        timestep_s: physics step (paper: 0.002 s, Gazebo's max step size).
        sensing_rate_hz: relative-state sensing, PIDs and touchdown test (paper: 100 Hz).
        gravity_m_s2: gravity of the dynamics (Gazebo world: 9.8; the formulas use 9.81, A17).
        settle_s: simulated time after a reset before the first observation (paper: 0.1 s);
            rounded to whole agent intervals, at least one.
        touchdown_tolerance_m: a point of the collision geometry within this height above the
            platform top counts as touching (a contact sensor fires before penetration).
        flight: the core's v_z and yaw PIDs above the flight controller.
        observer: the observation pipeline (noise, latency, filter reset).
        body: the airframe the flight controller believes (``[vehicle.body]``: a preset plus
            overrides and scale factors; default the RotorS Hummingbird).
        true_body: the airframe the physics flies, relative to ``body`` (model mismatch);
            None: the same.
        fc: the flight controller (a ``flight_controller`` component; ``rotors``: the RotorS
            emulation, built by the core without a registry; any other name is built from the
            installed plugins with its default config).
        fc_dir: folder a flight controller keeps its files in (firmware settings), e.g. the run
            folder; "": a temporary folder.
        rotors: the RotorS emulation's gains and attitude rate (``[vehicle.rotors]``), used when
            ``fc`` is ``rotors``.
        disturbance: wind with gusts, external force and torque (``[vehicle.disturbance]``),
            the same on every simulator: the core folds them into the wrench it hands over.
        sensing: the state estimator and the platform's motion capture between the physics and
            the observer (``[vehicle.sensing]``, :mod:`landing.vehicle.estimator`; off by default).
    """

    timestep_s: float = 0.002
    sensing_rate_hz: float = 100.0
    gravity_m_s2: float = 9.8
    settle_s: float = 0.1
    touchdown_tolerance_m: float = 0.005
    flight: FlightControllerConfig = field(default_factory=FlightControllerConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    body: BodySpec = field(default_factory=BodySpec)
    true_body: BodySpec | None = None
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    fc: str = "rotors"
    fc_dir: str = ""
    rotors: RotorsConfig = field(default_factory=RotorsConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)

    def __post_init__(self) -> None:
        if not (isinstance(self.fc, str) and self.fc):
            raise ConfigError(f"fc = {self.fc!r} must be the name of a flight controller (e.g. rotors, betaflight)")
        if not (isinstance(self.timestep_s, (int, float)) and 1e-6 <= self.timestep_s <= 0.1):
            raise ConfigError(f"timestep_s = {self.timestep_s!r} must be in [1e-6, 0.1] s (paper: 0.002)")
        if not (isinstance(self.sensing_rate_hz, (int, float)) and 0.1 <= self.sensing_rate_hz <= 1e6):
            raise ConfigError(f"sensing_rate_hz = {self.sensing_rate_hz!r} must be in [0.1, 1e6] Hz (paper: 100)")
        ratio = 1.0 / (self.sensing_rate_hz * self.timestep_s)
        if not (abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
            raise ConfigError(f"sensing_rate_hz = {self.sensing_rate_hz} must divide the physics rate "
                              f"1/timestep_s = {1 / self.timestep_s:g} Hz")
        if not 0 < self.gravity_m_s2 <= 100:
            raise ConfigError(f"gravity_m_s2 = {self.gravity_m_s2} must be in (0, 100]")
        if not 0 <= self.settle_s <= 60:
            raise ConfigError(f"settle_s = {self.settle_s} must be in [0, 60] s")
        if not 0 <= self.touchdown_tolerance_m <= 1:
            raise ConfigError(f"touchdown_tolerance_m = {self.touchdown_tolerance_m} must be in [0, 1] m")
        if self.sensing.active:
            self.sensing.check_rates(self.sensing_rate_hz)

    @property
    def physics_per_sensing(self) -> int:
        return int(round(1.0 / (self.sensing_rate_hz * self.timestep_s)))


class SimulatedVehicle:
    """N simulated vehicles over N platforms, advanced one agent interval at a time.

    ``flight_controller``: a built :class:`landing.FlightController` for ``simulator.n_envs``
    vehicles (``registry.build("flight_controller", name, ...)``); None: the RotorS emulation.
    ``veh.fc`` is the core's stack above it (v_z and yaw PIDs, the command ``veh.fc.cmd``).
    """

    def __init__(self, simulator: Simulator, motion: object, *, vehicle: VehicleParams,
                 platform: PlatformGeometry, agent_rate_hz: float, config: VehicleConfig = VehicleConfig(),
                 seed: int = 0, true_vehicle: VehicleParams | None = None,
                 flight_controller: FlightController | None = None) -> None:
        """``vehicle``: the body the flight controller believes; ``true_vehicle`` (default the
        same): the body the simulator was built with, whose rotors and geometry fly."""
        if not agent_rate_hz > 0:
            raise ConfigError(f"agent_rate_hz = {agent_rate_hz} must be > 0")
        self.sim, self.motion, self.vehicle, self.platform, self.config = simulator, motion, vehicle, platform, config
        self.true_vehicle = true_vehicle = true_vehicle or vehicle
        self.n = n = simulator.n_envs
        self.dt = config.timestep_s
        self.agent_dt = 1.0 / agent_rate_hz
        self.rng = np.random.default_rng(seed)
        self.env_rngs = [np.random.default_rng([seed, 7, i]) for i in range(n)]
        if flight_controller is None and config.fc != "rotors":
            flight_controller = build_flight_controller(config, n, vehicle, true_vehicle, seed)
        self.fc = FlightStack(vehicle, n, self.dt, config.flight, config.gravity_m_s2, flight_controller,
                              true_vehicle=true_vehicle, rotors=config.rotors)
        self.observer = Observer(config.observer, n, np.random.default_rng([seed, 1]))
        if not motion.state(np.zeros(n)).level:  # a tilting deck's observation from the start (a
            self.observer._deck_on()              # checkpoint's state then has the same shape)
        self.setpoints = Setpoints.hold(n)
        self.t_local = np.zeros(n)  # episode clock of each env (s)
        self._global_steps = 0
        self._agent_steps = 0
        self.settle_intervals = max(1, int(round(config.settle_s * agent_rate_hz)))
        self.touchdown = Touchdown(np.zeros(n, bool), np.full(n, np.nan), np.zeros((n, 3)), np.zeros((n, 3)),
                                   np.zeros((n, 3)), np.zeros(n, bool), np.zeros((n, 2)), np.zeros(n, bool))
        self.diverged = np.zeros(n, dtype=bool)
        # first contact and what follows, for the watched environments (landing.vehicle.contact)
        self.contact = ContactRecord(n)
        self.land_config = LandDetectorConfig()
        feats = getattr(simulator, "features", frozenset())
        self._engine_contact = "contact" in feats
        self.contact.forces = "contact_force" in feats and callable(getattr(simulator, "contact_forces", None))
        self._idle_thrust_n = idle_thrust_n(vehicle.thrust_to_weight * vehicle.mass_kg * config.gravity_m_s2,
                                            self.land_config)
        self._land_override = np.zeros(n, dtype=bool)
        self.clean_rel = (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n))
        self._rotor_pos = true_vehicle.rotor_positions_body_m
        self._box_half = np.asarray(true_vehicle.collision_box_m, dtype=float) / 2
        self._reach_m = float(max(np.linalg.norm(self._box_half),
                                  np.linalg.norm(self._rotor_pos, axis=1).max() + true_vehicle.rotor_radius_m))
        dist = config.disturbance
        self.wind = Wind(dist.wind, n, 1.0 / config.sensing_rate_hz, [seed, 11])
        self._wind_v = self.wind.velocity_m_s
        self._air_v = np.zeros((n, 3))
        self.external_force_world_n = np.tile(np.asarray(dist.external_force_world_n, dtype=float), (n, 1))
        self.external_torque_body_nm = np.tile(np.asarray(dist.external_torque_body_nm, dtype=float), (n, 1))
        self._drag_c = np.asarray(true_vehicle.body_drag_coefficients_n_s2_m2, dtype=float)
        self._mean_rotor_m = self._rotor_pos.mean(axis=0)
        self.ground_effect = dist.ground_effect
        self.estimator = (Estimator(config.sensing, n, config.sensing_rate_hz, config.gravity_m_s2,
                                    np.random.default_rng([seed, 13])) if config.sensing.active else None)
        self._rotor_radius_m = float(true_vehicle.rotor_radius_m)
        self.refresh_disturbance()
        self._state = simulator.vehicle_state()
        self._fused = None  # the one-call-per-interval loop (landing.vehicle.fastpath) where the simulator has it
        compiled = getattr(simulator, "compiled_step", None)
        if "compiled_step" in getattr(simulator, "features", ()) and callable(compiled):
            from .fastpath import FusedLoop

            self._fused = FusedLoop(self, compiled())
        from .fastpath import CompiledSensing

        self._fast_sense = CompiledSensing(self)  # the generic loop's tick in one compiled call

    def refresh_disturbance(self) -> None:
        """Re-derive whether any disturbance acts (after per-environment changes)."""
        # the undisturbed loop stays exactly today's (no air-velocity or wrench work per step)
        self.disturbed = bool(self.wind.active or self._drag_c.any() or self.external_force_world_n.any()
                              or self.external_torque_body_nm.any() or self.ground_effect.active)

    def set_disturbance(self, mask: np.ndarray, *, force_world_n: np.ndarray | None = None,
                        torque_body_nm: np.ndarray | None = None) -> None:
        """Per-environment external force (world) and torque (body) from now on (randomization)."""
        mask = np.asarray(mask, dtype=bool)
        if force_world_n is not None:
            self.external_force_world_n[mask] = force_world_n
        if torque_body_nm is not None:
            self.external_torque_body_nm[mask] = torque_body_nm
        self.refresh_disturbance()

    # ------------------------------------------------------------------ episode control
    def reset(self, mask: np.ndarray, position_m: np.ndarray, yaw_rad: np.ndarray | float = 0.0,
              setpoints: Setpoints | None = None, keep_clock: bool = False, above_platform: bool = False) -> None:
        """Start new episodes in the masked environments: vehicle at rest and level at
        ``position_m`` rows (with ``above_platform``: from the platform's origin at its newly
        drawn phase, so a start height over a heaving deck is over the deck where it is), at
        hover thrust; platform phase redrawn; observer restarted.

        A reset of every environment also restarts the shared clock (the physics steps per
        agent interval and the sensing phase count from it), so an episode replays exactly;
        ``keep_clock`` keeps it running, so that what an environment flies does not depend on
        whether the other environments happened to restart with it (training batches)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise ConfigError(f"reset mask must have shape ({self.n},), got {mask.shape}")
        if not mask.any():
            return
        if mask.all() and not keep_clock:
            self._global_steps = self._agent_steps = 0
        if hasattr(self.motion, "reset"):
            # each environment draws its platform phase from its own stream, so an agent's
            # training does not depend on which other seeds share the batch
            for i in np.flatnonzero(mask):
                one = np.zeros(self.n, dtype=bool)
                one[i] = True
                self.motion.reset(one, self.env_rngs[i])
        self.t_local[mask] = 0.0
        plat = self.motion.state(self.t_local)
        start = np.asarray(position_m, dtype=float).reshape(self.n, 3)
        vs = VehicleState.at_rest(start + plat.position_m if above_platform else start,
                                  np.broadcast_to(np.asarray(yaw_rad, dtype=float), (self.n,)))
        if not plat.level:
            check_deck_tilt(plat, where="the simulated vehicle's reset")
        self.sim.reset(mask, vs, plat)
        self.fc.reset(mask)
        self.observer.reset(mask)
        if self.estimator is not None:
            self.estimator.reset(mask, vs, plat)
        if self.wind.active:
            self.wind.reset(mask)
        self._wind_v = self.wind.velocity_m_s
        if setpoints is not None:
            self.set_setpoints(setpoints, mask)
        td = self.touchdown
        td.happened[mask] = False
        td.time_s[mask] = np.nan
        td.engine_contact[mask] = False
        td.on_tilted_deck[mask] = False
        self.diverged[mask] = False
        self.contact.reset(mask)
        cleared = mask & self._land_override  # the land detector's thrust override ends with its episode
        if cleared.any():
            self.setpoints.thrust_n[cleared] = np.nan
            self._land_override[cleared] = False
        self._state = self.sim.vehicle_state()

    def watch(self, mask: np.ndarray, config: LandDetectorConfig | None = None) -> None:
        """Record first contact and what follows in the masked environments (on: ``config``
        given, which also sets the land detector for every watched environment; off: None),
        and let the land detector fly them after their first contact."""
        mask = np.asarray(mask, dtype=bool)
        if config is None:
            self.contact.watched[mask] = False
            return
        self.land_config = config
        self._idle_thrust_n = idle_thrust_n(self.vehicle.thrust_to_weight * self.vehicle.mass_kg
                                            * self.config.gravity_m_s2, config)
        self.contact.watched[mask] = True

    def _apply_land(self, t_local: np.ndarray) -> bool:
        """The land detector's set-points for touched watched environments (level, idle
        collective, then disarmed); True if any environment is under it."""
        idle, off = self.contact.land_phase(t_local, self.land_config, self.touchdown.happened)
        rows = idle | off
        if not rows.any():
            return False
        sp = self.setpoints
        if sp.thrust_n is None:
            sp.thrust_n = np.full(self.n, np.nan)
        sp.roll_rad[rows] = 0.0
        sp.pitch_rad[rows] = 0.0
        sp.thrust_n[idle] = self._idle_thrust_n
        sp.thrust_n[off] = DISARM_THRUST_N
        self.fc.cmd[rows, 0] = 0.0
        self.fc.cmd[rows, 1] = 0.0
        self._land_override |= rows
        return True

    def _contact_tick(self, t_local: np.ndarray, position_m: np.ndarray, quat_wxyz: np.ndarray,
                      rel_v: np.ndarray, plat_pos: np.ndarray, contact_now: np.ndarray) -> bool:
        """A sensing tick of the contact record (watched rows) and the land detector; True if
        the land detector's set-points changed (a first contact or a disarm in this tick)."""
        rec = self.contact
        if self._engine_contact:
            touching = np.asarray(contact_now, dtype=bool)
        else:  # the documented fallback: the geometric test as the contact
            from ..types import PlatformState as _PS, VehicleState as _VS

            zeros = np.zeros_like(position_m)
            touching = touchdown_test(_VS(position_m, quat_wxyz, zeros, zeros), _PS(plat_pos, zeros, zeros),
                                      self.true_vehicle, self.platform, self.config.touchdown_tolerance_m)
        rec.tick(t_local, position_m, quat_wxyz, rel_v, plat_pos[:, 2] + self.platform.top_height_m,
                 touching, self._engine_contact, self._box_half, self.land_config.bounce_clearance_m)
        idle, off = rec.land_phase(t_local, self.land_config, self.touchdown.happened)
        thrust = self.setpoints.thrust_n
        want = np.where(off, DISARM_THRUST_N, np.where(idle, self._idle_thrust_n, np.nan))
        rows = idle | off
        if rows.any() and (thrust is None or not np.array_equal(thrust[rows], want[rows])):
            return self._apply_land(t_local)
        return False

    def reseed(self, seed: int) -> None:
        """Restart every random stream (platform phases, observation noise) from ``seed``."""
        self.rng = np.random.default_rng(seed)
        self.env_rngs = [np.random.default_rng([seed, 7, i]) for i in range(self.n)]
        self.observer.rng = np.random.default_rng([seed, 1])

    def observe_now(self, mask: np.ndarray) -> None:
        """Overwrite the masked rows of the observation with the current noise-free relative
        state (acceleration 0): a first observation without a settle interval."""
        mask = np.asarray(mask, dtype=bool)
        plat = self.platform_state()
        p, v, yaw = relative_state(self._state, plat)
        deck = None if plat.level else deck_observation(self._state, plat, self.platform.top_height_m,
                                                         self.platform.size_xy_m / 2)
        if deck is not None and self.observer.latest.deck_roll_rad is None:
            self.observer._deck_on()
        lt, ob = self.observer.latest, self.observer.observed
        for st in (lt,) if ob is lt else (lt, ob):  # the delivered observation and its average
            st.position_m[mask], st.velocity_m_s[mask], st.acceleration_m_s2[mask] = p[mask], v[mask], 0.0
            st.yaw_rad[mask], st.time_s[mask] = yaw[mask], self.t_local[mask]
            if deck is not None:
                self.observer._deliver_deck(st, mask, deck)

    def begin_episode(self, mask: np.ndarray) -> None:
        """The loop read the first observation s_0 of the masked environments (end of reset)."""
        self.observer.episode_start(mask)

    def set_setpoints(self, setpoints: Setpoints, mask: np.ndarray | None = None) -> None:
        rows = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        for name in ("roll_rad", "pitch_rad", "v_z_m_s", "yaw_rel_rad"):
            value = getattr(setpoints, name)
            if not (isinstance(value, np.ndarray) and value.shape == (self.n,)):
                value = np.broadcast_to(np.asarray(value, dtype=float), (self.n,))
            if not np.isfinite(value[rows].sum()):
                raise ConfigError(f"set-point {name} must be finite (got NaN or inf)")
        for name in ("roll_rad", "pitch_rad", "v_z_m_s", "yaw_rel_rad"):
            value = getattr(setpoints, name)
            getattr(self.setpoints, name)[rows] = value[rows] if np.ndim(value) else value
        for name in ("thrust_n", "yaw_rate_rad_s"):
            value = getattr(setpoints, name)
            if value is None:
                continue
            if getattr(self.setpoints, name) is None:
                setattr(self.setpoints, name, np.full(self.n, np.nan))
            getattr(self.setpoints, name)[rows] = np.broadcast_to(np.asarray(value, float), (self.n,))[rows]

    # ------------------------------------------------------------------ stepping
    @property
    def observation(self) -> RelativeState:
        """What the controller reads: the newest delivered observation (noise, delay and
        drops applied), or its moving average (``[vehicle.observer] average_samples``)."""
        return self.observer.observed

    def vehicle_state(self) -> VehicleState:
        return self._state

    def platform_state(self) -> PlatformState:
        return self.motion.state(self.t_local)

    def floor_drop_m(self) -> np.ndarray | None:
        """(N,) how far the fly zone's floor moves down now (the deck's lowest top point below a
        level deck's top on the ground), None for level decks on the ground (:func:`landing.deck.floor_drop_m`)."""
        return floor_drop_m(self.platform_state(), self.platform.top_height_m, self.platform.size_xy_m / 2)

    def advance(self, setpoints: Setpoints | None = None, duration_s: float | None = None) -> None:
        """Hold ``setpoints`` and simulate one agent interval (or ``duration_s``) for all N."""
        if setpoints is not None:
            self.set_setpoints(setpoints)
        if self._land_override.any() or self.contact.watched.any():
            self._apply_land(self.t_local)
        if duration_s is None:
            self._agent_steps += 1
            target = int(round(self._agent_steps * self.agent_dt / self.dt))
            n_phys = max(0, target - self._global_steps)
        else:
            n_phys = int(round(duration_s / self.dt))
        self._run(n_phys)

    def _run(self, n_phys: int) -> None:
        if n_phys <= 0:
            return
        cfg, sim, fc = self.config, self.sim, self.fc
        fc.set_attitude(self.setpoints.roll_rad, self.setpoints.pitch_rad)
        k_sense = cfg.physics_per_sensing
        times = self.t_local[None, :] + self.dt * np.arange(n_phys + 1)[:, None]
        plat = self.motion.state(times)  # (n_phys + 1, N, 3): the prescribed platform per step
        pos_k, vel_k, acc_k = plat.position_m, plat.velocity_m_s, plat.acceleration_m_s2
        ps = PlatformState(pos_k[0], vel_k[0], acc_k[0])
        tilted = not plat.level
        if tilted:  # a deck with an attitude: carried through the loops (the fused one: physics only)
            check_deck_tilt(plat, where="the simulated vehicle")
            quat_k, omega_k = _attitude_rows(plat)
            ps.quaternion_wxyz, ps.angular_velocity_rad_s = quat_k[0], omega_k[0]
        state = self._state
        phase = self._global_steps % k_sense
        if (self._fused is not None and (not tilted or self._fused.carries_tilt())
                and self._fused.applies()):  # one compiled call (landing.vehicle.fastpath)
            if tilted:
                self._fused.run(n_phys, phase, pos_k, vel_k, acc_k, times, quat_k, omega_k)
            else:
                self._fused.run(n_phys, phase, pos_k, vel_k, acc_k, times)
            self._global_steps += n_phys
            self.t_local += n_phys * self.dt
            self._state = sim.vehicle_state()
            return
        sim_step, read, control, sense = sim.step, sim.vehicle_state, fc.physics_step, self._sense
        forces_on = self.contact.forces and bool(self.contact.watched.any())
        add_forces, window = self.contact.add_forces, self.land_config.impulse_window_s
        if self.disturbed:
            air, drag_c, mean_r = self._air_v, self._drag_c, self._mean_rotor_m
            f_ext, tau_ext = self.external_force_world_n, self.external_torque_body_nm
            ge, deck_xy, deck_top = self.ground_effect, self.platform.size_xy_m, self.platform.top_height_m
            for k in range(n_phys):
                ps.position_m, ps.velocity_m_s, ps.acceleration_m_s2 = pos_k[k], vel_k[k], acc_k[k]
                if tilted:
                    ps.quaternion_wxyz, ps.angular_velocity_rad_s = quat_k[k], omega_k[k]
                if phase == 0:
                    if self.wind.active:
                        self._wind_v = self.wind.step()
                    sense(state, ps, times[k])
                phase += 1
                if phase == k_sense:
                    phase = 0
                np.subtract(state.velocity_m_s, self._wind_v, out=air)
                wrench = control(state, air)
                add_disturbance(wrench, state.quaternion_wxyz, air, drag_c, f_ext, tau_ext, mean_r)
                if ge.active:
                    add_ground_effect(wrench, state.position_m, state.quaternion_wxyz, ps.position_m, deck_xy, deck_top,
                                      self._rotor_pos, self._rotor_radius_m, ge)
                sim_step(wrench, ps)
                if forces_on:
                    add_forces(sim.contact_forces(), self.dt, times[k], window)
                state = read()
            self._global_steps += n_phys
            self.t_local += n_phys * self.dt
            self._state = state
            return
        for k in range(n_phys):
            ps.position_m, ps.velocity_m_s, ps.acceleration_m_s2 = pos_k[k], vel_k[k], acc_k[k]
            if tilted:
                ps.quaternion_wxyz, ps.angular_velocity_rad_s = quat_k[k], omega_k[k]
            if phase == 0:
                sense(state, ps, times[k])
            phase += 1
            if phase == k_sense:
                phase = 0
            sim_step(control(state), ps)
            if forces_on:
                add_forces(sim.contact_forces(), self.dt, times[k], window)
            state = read()
        self._global_steps += n_phys
        self.t_local += n_phys * self.dt
        self._state = state

    def _sense(self, state: VehicleState, plat: PlatformState, t_local: np.ndarray) -> None:
        """A sensing tick: observer sample, v_z and yaw PIDs, touchdown test, divergence."""
        if self.contact.watched.any():
            p, v, yaw = relative_state(state, plat)
            if np.isfinite(v.sum()):
                if plat.level:
                    self._contact_tick(t_local, state.position_m, state.quaternion_wxyz, v, plat.position_m,
                                       self.sim.contacts())
                else:  # the record in the deck's frame: there the deck is level at the origin
                    pos_d, quat_d, v_d = self._in_deck(state, plat)
                    self._contact_tick(t_local, pos_d, quat_d, v_d, np.zeros_like(pos_d), self.sim.contacts())
        if (self._fast_sense is not None and self.observer._compiled and self.estimator is None
                and plat.level and self._fast_sense(state, plat, t_local)):
            return  # (the observer's compiled paths: no noise, drops or decimation in any env)
        p, v, yaw = relative_state(state, plat)
        if not (np.isfinite(p.sum()) and np.isfinite(v.sum())):
            finite = np.isfinite(state.position_m).all(axis=1) & np.isfinite(state.velocity_m_s).all(axis=1)
            self._handle_divergence(~finite, state, plat)
            p, v, yaw = relative_state(state, plat)
        self.clean_rel = (p, v, yaw)
        if self.estimator is not None:  # the controller and the PIDs read the sensing chain's estimate
            p, v_read, yaw = relative_state(*self.estimator.step(state, plat))
        else:
            v_read = v
        deck = None if plat.level else deck_observation(state, plat, self.platform.top_height_m,
                                                         self.platform.size_xy_m / 2)
        self.observer.sample(p, v_read, yaw, t_local, deck)
        sp = self.setpoints
        self.fc.update_pids(sp.v_z_m_s, -v_read[:, 2], sp.yaw_rel_rad, yaw, 1.0 / self.config.sensing_rate_hz)
        if sp.thrust_n is not None:
            direct = np.isfinite(sp.thrust_n)
            self.fc.thrust_cmd[direct] = sp.thrust_n[direct]
        if sp.yaw_rate_rad_s is not None:
            direct = np.isfinite(sp.yaw_rate_rad_s)
            self.fc.yaw_rate_cmd[direct] = sp.yaw_rate_rad_s[direct]
        self._check_touchdown(state, plat, v, t_local)

    def _check_touchdown(self, state: VehicleState, plat: PlatformState, rel_v: np.ndarray,
                         t_local: np.ndarray) -> None:
        td = self.touchdown
        td.engine_contact |= self.sim.contacts()
        if plat.level:
            # cheap pre-filter: nothing of the vehicle reaches lower than its reach below the centre
            low = state.position_m[:, 2] - self._reach_m <= plat.position_m[:, 2] + self.platform.top_height_m \
                + self.config.touchdown_tolerance_m
        else:  # a tilted deck: the test itself (in the deck's frame)
            low = np.ones(self.n, dtype=bool)
        new = low & ~td.happened
        if not new.any():
            return
        hit = touchdown_test(state, plat, self.true_vehicle, self.platform, self.config.touchdown_tolerance_m)
        new &= hit
        if new.any():
            td.happened |= new
            td.time_s[new] = t_local[new]
            td.vehicle_position_m[new] = state.position_m[new]
            td.platform_position_m[new] = plat.position_m[new]
            if not plat.level:  # deck minus vehicle in the deck's frame (z along its normal)
                pos_d, _, rel_v = self._in_deck(state, plat)
                td.deck_offset_m[new] = pos_d[new, :2]
                td.on_tilted_deck[new] = True
            td.relative_velocity_m_s[new] = rel_v[new]

    def _in_deck(self, state: VehicleState, plat: PlatformState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The vehicle in a tilted deck's frame (:func:`landing.deck.vehicle_in_deck_frame`)."""
        return vehicle_in_deck_frame(plat, state.position_m, state.quaternion_wxyz, state.velocity_m_s,
                                     self.platform.top_height_m, self.platform.size_xy_m / 2)

    def _handle_divergence(self, bad: np.ndarray, state: VehicleState, plat: PlatformState) -> None:
        """End diverged environments cleanly: park them at rest so the others keep running."""
        self.diverged |= bad
        park = np.where(bad[:, None], 0.0, state.position_m)
        park[:, 2] = np.where(bad, 10.0, park[:, 2])
        self.sim.reset(bad, VehicleState.at_rest(np.nan_to_num(park)), plat)
        self.fc.reset(bad)
        state_now = self.sim.vehicle_state()
        for name in ("position_m", "quaternion_wxyz", "velocity_m_s", "angular_velocity_rad_s"):
            getattr(state, name)[bad] = getattr(state_now, name)[bad]


def _attitude_rows(plat: PlatformState) -> tuple[np.ndarray, np.ndarray]:
    """(..., 4) quaternions and (..., 3) angular velocities of a deck with an attitude, for any
    leading shape (the loop's (steps, N) rows); the identity / zero where one is left out."""
    q = plat.quaternion_wxyz
    if q is None:
        q = np.zeros(plat.position_m.shape[:-1] + (4,))
        q[..., 0] = 1.0
    w = plat.angular_velocity_rad_s
    return np.asarray(q, dtype=float), (np.zeros_like(plat.position_m) if w is None else np.asarray(w, dtype=float))
