"""The fused loop: one compiled call per agent interval instead of ~4 Python calls per physics step.

At small N the simulated vehicle's speed is set by Python crossings, not arithmetic: at N = 1 a
MuJoCo step of one quadrotor costs a few microseconds, the generic loop of
:class:`landing.vehicle.simulated.SimulatedVehicle` spends several times that in the simulator's ``step`` and
``vehicle_state`` wrappers, the flight-controller call and per-tick sensing. A simulator that
can hand out its step as C functions (the optional ``compiled_step`` feature, see
:class:`CompiledStep`) lets this module run the whole agent interval in one numba kernel
(the kernels are :mod:`.kernels`):

* every physics step: the core's attitude controller and motor model (the same compiled
  kernel as the generic path, :func:`landing.vehicle.flight._attitude_motor_kernel`) reading the
  engine's state through numpy views of its memory, the world wrench written into the engine,
  the engine's own two-phase step called through its C entry points;
* every sensing tick: relative state, observer sample (its no-noise/no-delay fast path), the v_z
  and yaw PIDs, direct thrust / yaw-rate overrides, the touchdown test and engine contacts.

The loop, the flight controller and the sensing stay the core's (they are the same kernels
the generic path calls); the simulator stays the real engine. Anything the kernel does not
cover returns to Python at that sensing tick: an observer with noise, drops or delay (then
only the physics between ticks is fused) and a diverged state (handled by the generic code).
Same inputs give the same trajectories as the generic path, bit for bit
(``tests/test_speed_equivalence.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .kernels import _interval_kernel, _out_of_reach, _sense_kernel

__all__ = ["CompiledStep", "DeckPose"]


@dataclass(frozen=True)
class CompiledStep:
    """A simulator's physics step as C functions plus views of its state (feature ``compiled_step``).

    One physics step is: write the platform rows, ``step1(model, data)``, write the world wrench,
    ``step2(model, data)`` (MuJoCo's ``mj_step1`` / ``mj_step2``: the wrench is rotated with the
    attitude of this step, as the generic ``Simulator.step`` does). The arrays are views of the
    engine's memory, valid until ``Simulator.close``.

    Attributes:
        step1, step2: ctypes functions ``void f(size_t model, size_t data)``.
        model, data: their two arguments (addresses).
        qpos_vehicle: (N, 7) engine positions (env offset included) and quaternions (w, x, y, z).
        qvel_vehicle: (N, 6) world linear velocity (m/s) and body angular velocity (rad/s).
        platform_position_m, platform_velocity_m_s: (N, 3) prescribed platform rows (env-local).
        wrench_world: (N, 6) world force (N) and torque (N m) at the body origin, held by the
            engine over the step.
        offsets_m: (N, 3) env offset inside the engine's world.
        skip_contacts: optional ``f(skip: bool)``: skip the engine's collision detection in the
            following steps (the simulator turns it back on in its own ``step``/``reset``); the
            loop asks for it only over an interval in which no vehicle can come within
            ``contact_margin_m`` (the engine's largest geom margin) of its platform or the ground.
        contact_force_n: optional (N,) view of the engine's vehicle-platform normal force (N) of
            the step just taken, valid after ``step2`` (feature ``contact_force``; MuJoCo: the
            platforms' touch sensors): the loop adds it to the contact record every step.
        deck_pose: optional :class:`DeckPose`, how the loop tilts the engine's decks each step
            (a simulator without it flies a tilted deck in the generic loop).

    Engine contacts are still read through ``Simulator.contacts``, and only at the sensing
    ticks where they can matter: some vehicle reaches low enough to touch its platform and has
    not touched it yet this episode (the touchdown test's pre-filter, a necessary condition).
    (MuJoCo's contact sensors would do it in the engine, but each scans every contact: at
    N = 150 landed vehicles they doubled the step's cost.)
    """

    step1: Any
    step2: Any
    model: int
    data: int
    qpos_vehicle: np.ndarray
    qvel_vehicle: np.ndarray
    platform_position_m: np.ndarray
    platform_velocity_m_s: np.ndarray
    wrench_world: np.ndarray
    offsets_m: np.ndarray
    skip_contacts: Any = None
    contact_margin_m: float = 0.0
    contact_force_n: Any = None
    deck_pose: Any = None


@dataclass(frozen=True)
class DeckPose:
    """Views of an engine's platform geoms for a tilted deck in the fused loop: each step writes
    the deck's rotation and the rotated box centre into the geoms and touch sites, and the deck's
    material velocity under the vehicle into the platform's sliding velocity
    (:func:`landing.deck.pose_deck_geoms`, what the simulator's own ``step`` does).

    Attributes:
        geom_quat, geom_pos, site_quat, site_pos: the engine's (ngeom, 4), (ngeom, 3), (nsite, 4),
            (nsite, 3) body-frame poses (MuJoCo: ``model.geom_quat`` ...).
        geom_ids, site_ids: (N,) the platform box geom and touch site of each environment.
        centre_m: (N, 3) each box's centre in its body frame while level.
        prepare: ``f()`` called before the first tilted step (MuJoCo: geoms no longer "in the
            body's frame").
    """

    geom_quat: np.ndarray
    geom_pos: np.ndarray
    site_quat: np.ndarray
    site_pos: np.ndarray
    geom_ids: np.ndarray
    site_ids: np.ndarray
    centre_m: np.ndarray
    prepare: Any


def _delay_line(obs: Any) -> tuple[Any, ...]:
    """The compiled tick's observer arguments: whether samples go through the delay line, the
    line (:class:`landing.vehicle.observer.Observer`'s ring), per-env delays and their maximum."""
    return (not obs._plain, *obs._ring, obs._ring_i, obs._params["delay_samples"], obs._max_delay)


class FusedLoop:
    """The fused loop bound to one :class:`landing.vehicle.simulated.SimulatedVehicle` (built by it when its
    simulator offers ``compiled_step``; used while it flies the in-tree ``rotors`` flight
    controller without disturbances, see :meth:`applies`)."""

    def __init__(self, veh: Any, compiled: CompiledStep) -> None:
        self.veh, self.c, self.sim = veh, compiled, veh.sim
        n = veh.n
        self._buf = [np.zeros((n, 3)) for _ in range(3)]  # env-local position, relative p, relative v
        self._contact_now = np.zeros(n, dtype=np.bool_)
        self._yaw = np.zeros(n)
        self._obs_t = np.zeros(n)
        self._sp = np.zeros((n, 4))
        self._pid_out = np.zeros(n)
        self._fc_i = np.zeros(3, dtype=np.int64)
        self._fc_f = np.array([1.0 / veh.config.sensing_rate_hz, veh.observer._cutoff])
        self._td_f = np.array([veh.platform.size_xy_m / 2, veh.platform.top_height_m,
                               veh.config.touchdown_tolerance_m, veh._reach_m])
        self._rotor_r = float(veh.true_vehicle.rotor_radius_m)
        self._wind_ticked = np.zeros(1, dtype=np.int64)
        self._quat_c, self._omega_c, self._vel_c = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3))
        w = veh.fc.controller.rotors.wrench if hasattr(veh.fc.controller, "rotors") else None
        self._w = None if w is None else (w.rotor_forces_body_n, w.rotor_torques_body_nm, w.force_body_n,
                                          w.torque_body_nm, w.force_world_n, w.torque_world_nm)
        # the fastest a vehicle can fall: gravity plus full thrust pointing down, doubled for
        # drag and external forces (the contact skip only needs a bound)
        body = veh.true_vehicle
        self._fall_m_s2 = 2.0 * 9.81 * (1.0 + body.thrust_to_weight) + 2.0 * float(
            np.abs(veh.external_force_world_n).max(initial=0.0)) / body.mass_kg
        self._contact_margin = 0.05 + float(compiled.contact_margin_m)
        self._no_force = np.zeros(n)
        dp = compiled.deck_pose
        self._rows = np.arange(n, dtype=np.int64)
        # a level deck passes placeholders of the tilted arguments' types (one compiled signature)
        self._deck = (dp.geom_quat, dp.geom_pos, dp.site_quat, dp.site_pos, dp.geom_ids, dp.site_ids, dp.centre_m) \
            if dp is not None else (np.zeros((1, 4)), np.zeros((1, 3)), np.zeros((1, 4)), np.zeros((1, 3)),
                                    np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros((1, 3)))
        self._level_q, self._level_w = np.zeros((1, n, 4)), np.zeros((1, n, 3))

    def carries_tilt(self) -> bool:
        """The simulator hands out its decks' geoms (:class:`DeckPose`): a tilted deck flies here too."""
        return self.c.deck_pose is not None

    def applies(self) -> bool:
        """The kernel covers this configuration: the same simulator, the RotorS emulation as
        the flight controller, and no turbulence (a steady wind, body drag and external
        force/torque are folded in; Dryden gusts, the ground effect and the sensing chain's estimator: the generic loop)."""
        from .flight import RotorsEmulation

        veh = self.veh
        return (veh.sim is self.sim and type(veh.fc.controller) is RotorsEmulation and not veh.wind.gusty
                and not veh.ground_effect.active and veh.estimator is None)

    def compiled_sensing(self) -> bool:
        """Sensing runs in the kernel when the observer has no noise, drops or decimation in
        any environment (latency is compiled too; randomization may change that per episode)."""
        return bool(self.veh.observer._compiled)

    def run(self, n_phys: int, phase: int, pos_k: np.ndarray, vel_k: np.ndarray, acc_k: np.ndarray,
            times: np.ndarray, quat_k: np.ndarray | None = None, omega_k: np.ndarray | None = None) -> None:
        """``n_phys`` physics steps from sensing phase ``phase``; the platform rows and episode
        times of every step are given ((n_phys + 1, N, ...) arrays); ``quat_k`` / ``omega_k``: a
        tilted deck's attitude rows (then every sensing tick is Python's, the physics fused)."""
        veh, c = self.veh, self.c
        stack, obs, td, sp = veh.fc, veh.observer, veh.touchdown, veh.setpoints
        fc = stack.controller
        tilted = quat_k is not None
        if tilted:
            c.deck_pose.prepare()
        else:
            quat_k, omega_k = self._level_q, self._level_w
        spa = self._sp
        spa[:, 0] = sp.v_z_m_s
        spa[:, 1] = sp.yaw_rel_rad
        spa[:, 2] = np.nan if sp.thrust_n is None else sp.thrust_n
        spa[:, 3] = np.nan if sp.yaw_rate_rad_s is None else sp.yaw_rate_rad_s
        self._fc_i[:] = fc._step_count, fc.config.attitude_decimation, 0
        vz, yw = stack.v_z_pid.gains, stack.yaw_pid.gains
        sense_here = self.compiled_sensing() and not tilted
        lt = obs.latest
        pos, rel_p, rel_v = self._buf
        k, k_sense, skip, ready = 0, veh.config.physics_per_sensing, False, False
        ps = None
        disturbed = bool(veh.disturbed)
        wind_before = veh._wind_v
        wind_after = veh.wind.step() if (disturbed and veh.wind.active) else wind_before  # steady: no draws
        self._wind_ticked[0] = 0
        rec = veh.contact
        watching = bool(rec.watched.any())
        has_force = rec.forces and watching and c.contact_force_n is not None
        force_n = c.contact_force_n if has_force else self._no_force
        if c.skip_contacts is not None and not tilted:
            c.skip_contacts(_out_of_reach(c.qpos_vehicle, c.qvel_vehicle, c.offsets_m, pos_k, veh.platform.top_height_m,
                                          veh._reach_m, n_phys * self.sim.timestep_s, self._fall_m_s2,
                                          self._contact_margin))
        while True:
            k_stop = _interval_kernel(
                c.step1, c.step2, c.model, c.data, k, n_phys, (phase + k) % k_sense, k_sense, skip,
                sense_here, ready, c.qpos_vehicle, c.qvel_vehicle, c.platform_position_m,
                c.platform_velocity_m_s, c.wrench_world, c.offsets_m, self._contact_now, pos_k, vel_k, times,
                self._fc_i, self._fc_f, stack.cmd, fc.rotor_speed, fc._speed_cmd, fc._params, fc._gains,
                fc._acc_to_speed2, fc._directions, fc._rotor_pos, fc._out, spa, stack.v_z_pid.state,
                vz.kp, vz.ki, vz.kd, vz.windup, vz.lower, vz.upper, stack.yaw_pid.state,
                yw.kp, yw.ki, yw.kd, yw.windup, yw.lower, yw.upper, self._pid_out,
                pos, rel_p, rel_v, self._yaw, lt.position_m, lt.velocity_m_s, lt.acceleration_m_s2,
                lt.yaw_rad, lt.time_s, self._obs_t, obs._all_valid, obs._prev_v, obs._prev_t, obs._accel,
                obs._zero_next, obs.samples_taken, td.happened, td.time_s, td.vehicle_position_m,
                td.platform_position_m, td.relative_velocity_m_s, td.engine_contact, self._td_f,
                veh._box_half, veh._rotor_pos, self._rotor_r, disturbed, wind_before, wind_after,
                self._wind_ticked, veh._air_v, veh._drag_c, veh.external_force_world_n, veh.external_torque_body_nm,
                veh._mean_rotor_m, *self._w, self._quat_c, self._omega_c, self._vel_c, *_delay_line(obs),
                rec.watched, has_force, force_n, rec.peak_step_force_n, rec.impulse_n_s, self.sim.timestep_s,
                rec.first_time_s, veh.land_config.impulse_window_s, rec.force_integral_n_s,
                tilted, quat_k, omega_k, self._rows, *self._deck)
            if k_stop >= n_phys:
                break
            if k_stop < 0:  # the engine's contacts for this tick, then the tick in the kernel
                self._contact_now[:] = veh.sim.contacts()
                k, skip, ready = -k_stop - 1, False, True
                if watching and veh._contact_tick(times[k], pos, c.qpos_vehicle[:, 3:7], rel_v, pos_k[k],
                                                  self._contact_now):
                    spa[:, 2] = sp.thrust_n  # the land detector's collective from this tick on
                continue
            # a sensing tick the kernel leaves to Python (noisy observer, divergence): the
            # generic code, on the engine's current state, then on with the physics
            if ps is None:
                from ..types import PlatformState

                ps = PlatformState(pos_k[0], vel_k[0], acc_k[0])
            ps.position_m, ps.velocity_m_s, ps.acceleration_m_s2 = pos_k[k_stop], vel_k[k_stop], acc_k[k_stop]
            if tilted:
                ps.quaternion_wxyz, ps.angular_velocity_rad_s = quat_k[k_stop], omega_k[k_stop]
            veh._sense(veh.sim.vehicle_state(), ps, times[k_stop])
            self._fc_i[2] = 0
            k, skip, ready = k_stop, True, False
        fc._step_count = int(self._fc_i[0])
        if disturbed and veh.wind.active and self._wind_ticked[0]:
            veh._wind_v = wind_after
        if self._fc_i[2]:
            veh.clean_rel = (rel_p.copy(), rel_v.copy(), self._yaw.copy())


class CompiledSensing:
    """The generic loop's sensing tick as one compiled call (any simulator, any flight
    controller): used by :meth:`landing.vehicle.simulated.SimulatedVehicle._sense` while the observer takes
    its no-noise/drop/delay path; a non-finite state falls back to the Python tick."""

    def __init__(self, veh: Any) -> None:
        self.veh = veh
        n = veh.n
        self._rel = (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n))
        self._obs_t, self._pid_out, self._sp = np.zeros(n), np.zeros(n), np.zeros((n, 4))
        self._fc_i = np.zeros(3, dtype=np.int64)
        self._fc_f = np.array([1.0 / veh.config.sensing_rate_hz, veh.observer._cutoff])
        self._td_f = np.array([veh.platform.size_xy_m / 2, veh.platform.top_height_m,
                               veh.config.touchdown_tolerance_m, veh._reach_m])
        self._rotor_r = float(veh.true_vehicle.rotor_radius_m)
        self._wind_ticked = np.zeros(1, dtype=np.int64)
        self._quat_c, self._omega_c, self._vel_c = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3))
        w = veh.fc.controller.rotors.wrench if hasattr(veh.fc.controller, "rotors") else None
        self._w = None if w is None else (w.rotor_forces_body_n, w.rotor_torques_body_nm, w.force_body_n,
                                          w.torque_body_nm, w.force_world_n, w.torque_world_nm)

    def __call__(self, state: Any, plat: Any, t_local: np.ndarray) -> bool:
        veh = self.veh
        stack, obs, td, sp = veh.fc, veh.observer, veh.touchdown, veh.setpoints
        spa = self._sp
        spa[:, 0] = sp.v_z_m_s
        spa[:, 1] = sp.yaw_rel_rad
        spa[:, 2] = np.nan if sp.thrust_n is None else sp.thrust_n
        spa[:, 3] = np.nan if sp.yaw_rate_rad_s is None else sp.yaw_rate_rad_s
        vz, yw = stack.v_z_pid.gains, stack.yaw_pid.gains
        lt = obs.latest
        rel_p, rel_v, rel_yaw = self._rel
        f = np.ascontiguousarray
        ok = _sense_kernel(
            f(t_local, dtype=float), f(state.position_m, dtype=float), f(state.quaternion_wxyz, dtype=float),
            f(state.velocity_m_s, dtype=float), f(plat.position_m, dtype=float), f(plat.velocity_m_s, dtype=float),
            rel_p, rel_v, rel_yaw, np.asarray(veh.sim.contacts(), dtype=np.bool_), lt.position_m, lt.velocity_m_s,
            lt.acceleration_m_s2, lt.yaw_rad, lt.time_s, self._obs_t, obs._all_valid, obs._prev_v, obs._prev_t,
            obs._accel, obs._zero_next, obs.samples_taken, self._fc_i, self._fc_f, spa, stack.cmd,
            stack.v_z_pid.state, vz.kp, vz.ki, vz.kd, vz.windup, vz.lower, vz.upper, stack.yaw_pid.state,
            yw.kp, yw.ki, yw.kd, yw.windup, yw.lower, yw.upper, self._pid_out, td.happened, td.time_s,
            td.vehicle_position_m, td.platform_position_m, td.relative_velocity_m_s, td.engine_contact,
            self._td_f, veh._box_half, veh._rotor_pos, self._rotor_r, *_delay_line(obs))
        if ok:
            veh.clean_rel = (rel_p.copy(), rel_v.copy(), rel_yaw.copy())
        return bool(ok)
