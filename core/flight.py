"""Flight-controller emulation, once for every simulator, vectorised over N vehicles.

The chain of the paper's simulation (METHOD.md section 7): set-points (roll, pitch, v_z,
relative yaw) -> vertical-velocity PID and yaw PID at 100 Hz (thrust and yaw-rate commands)
-> RotorS roll-pitch-yawrate-thrust attitude controller at the physics rate -> rotor
allocation -> first-order motor model -> rotor forces and torques (thrust, drag torque, rotor
drag, rolling moment), handed to the simulator as a :class:`landing.BodyWrench`.

The per-physics-step part is one numba kernel: per-step Python work, not arithmetic, sets the
speed of a 500 Hz loop (``bench/bench_kernels.py`` measures the compiled kernel against the same
code interpreted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from .errors import ConfigError
from .rotation import rotation_into
from .pid import PID, PIDGains
from .types import BodyWrench, VehicleParams, VehicleState

__all__ = ["AttitudeGains", "FlightControllerConfig", "FlightController", "allocation_matrix", "rotor_physics",
           "scaled_v_z_gains"]


@dataclass(frozen=True, kw_only=True)
class AttitudeGains:
    """RotorS roll-pitch-yawrate-thrust controller gains (hummingbird yaml)."""

    attitude: tuple[float, float, float] = (0.7, 0.7, 0.035)
    angular_rate: tuple[float, float, float] = (0.1, 0.1, 0.025)
    #: the inertia these torque gains were tuned for: RotorS normalises them by inertia, so a
    #: body with inertia J flies the same attitude response with gains scaled by J / J_ref
    reference_inertia_kg_m2: tuple[float, float, float] = (0.007, 0.007, 0.012)


@dataclass(frozen=True, kw_only=True)
class FlightControllerConfig:
    """The low-level stack's gains, limits and rates (METHOD.md 7.2-7.5, A20, A23).

    Attributes:
        attitude: RotorS attitude gains.
        v_z: vertical-velocity PID (output total thrust, N).
        yaw: yaw PID (output yaw-rate command, rad/s).
        pid_rate_hz: rate of the v_z and yaw PIDs and of sensing.
        attitude_decimation: run the attitude controller every k-th physics step (1 = at the
            physics rate, as RotorS does; larger values hold its rotor commands in between).
        reference_mass_kg: the mass the v_z PID (output in N) was tuned for; a body of mass m
            uses its gains and limits scaled by m / reference_mass_kg, so every airframe gets
            the same vertical response in m/s^2.
    """

    attitude: AttitudeGains = AttitudeGains()
    v_z: PIDGains = PIDGains(kp=5.0, ki=10.0, windup=10.0, lower=0.0, upper=10.0)
    yaw: PIDGains = PIDGains(kp=8.0, ki=1.0, windup=5.0, lower=-math.pi, upper=math.pi)
    pid_rate_hz: float = 100.0
    attitude_decimation: int = 1
    reference_mass_kg: float = 0.716

    def __post_init__(self) -> None:
        if not (isinstance(self.reference_mass_kg, (int, float)) and self.reference_mass_kg > 0):
            raise ConfigError(f"flight controller: reference_mass_kg = {self.reference_mass_kg!r} must be > 0")
        if not all(j > 0 for j in self.attitude.reference_inertia_kg_m2):
            raise ConfigError("flight controller: attitude.reference_inertia_kg_m2 must be three numbers > 0")
        if not self.pid_rate_hz > 0:
            raise ConfigError(f"flight controller: pid_rate_hz = {self.pid_rate_hz} must be > 0")
        if not (isinstance(self.attitude_decimation, int) and self.attitude_decimation >= 1):
            raise ConfigError("flight controller: attitude_decimation must be an integer >= 1")


def allocation_matrix(vehicle: VehicleParams) -> np.ndarray:
    """RotorS allocation A (4 x n_rotors): rows roll torque, pitch torque, yaw torque, thrust."""
    a = np.asarray(vehicle.rotor_angles_rad)
    d = np.asarray(vehicle.rotor_directions, dtype=float)
    kf, km, arm = vehicle.rotor_force_constant_n_s2, vehicle.rotor_moment_constant_m, vehicle.arm_length_m
    return np.stack([np.sin(a) * arm * kf, -np.cos(a) * arm * kf, -d * kf * km, np.full_like(a, kf)])


@numba.njit(cache=True, fastmath=False)
def _attitude_motor_kernel(quat, omega_b, vel_w, cmd, rotor_speed, speed_cmd, run_attitude, params, gains,
                           acc_to_speed2, directions, rotor_pos, out):
    """One physics step of attitude control, motor lag and rotor forces for N vehicles.

    cmd columns: roll_ref, pitch_ref, yaw_rate_cmd, thrust_cmd. params (N, 8), the rotor physics
    of each vehicle's true body: dt, max_speed, tau_up, tau_down, k_f, k_m, c_d, c_r. vel_w: the
    air-relative velocity (world frame) the rotors see. gains rows: K_R / J, K_omega / J. out columns: rotor forces
    (n_rotors x 3), pure torques (3), force body (3), torque body (3), force world (3), torque world (3).
    """
    gain_r = gains[0]
    gain_w = gains[1]
    nr_ = rotor_speed.shape[1]
    o_t = 3 * nr_
    n = quat.shape[0]
    nr = rotor_speed.shape[1]
    R = np.empty((3, 3))
    Rd = np.empty((3, 3))
    for i in range(n):
        dt, max_speed, tau_up, tau_down = params[i, 0], params[i, 1], params[i, 2], params[i, 3]
        kf, km, cd, cr = params[i, 4], params[i, 5], params[i, 6], params[i, 7]
        alpha_up = math.exp(-dt / tau_up)
        alpha_down = math.exp(-dt / tau_down)
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        rotation_into(w, x, y, z, R)
        if run_attitude:
            yaw = math.atan2(R[1, 0], R[0, 0])
            cy, sy = math.cos(yaw), math.sin(yaw)
            cr_, sr_ = math.cos(cmd[i, 0]), math.sin(cmd[i, 0])
            cp, sp = math.cos(cmd[i, 1]), math.sin(cmd[i, 1])
            # R_des = Rz(yaw) Rx(roll) Ry(pitch)
            rxry00, rxry01, rxry02 = cp, 0.0, sp
            rxry10, rxry11, rxry12 = sr_ * sp, cr_, -sr_ * cp
            rxry20, rxry21, rxry22 = -cr_ * sp, sr_, cr_ * cp
            Rd[0, 0] = cy * rxry00 - sy * rxry10; Rd[0, 1] = cy * rxry01 - sy * rxry11
            Rd[0, 2] = cy * rxry02 - sy * rxry12
            Rd[1, 0] = sy * rxry00 + cy * rxry10; Rd[1, 1] = sy * rxry01 + cy * rxry11
            Rd[1, 2] = sy * rxry02 + cy * rxry12
            Rd[2, 0] = rxry20; Rd[2, 1] = rxry21; Rd[2, 2] = rxry22
            # E = 0.5 (Rd^T R - R^T Rd); e_R = vee(E)
            e = np.zeros(3)
            for (a, b, k) in ((2, 1, 0), (0, 2, 1), (1, 0, 2)):
                m1 = 0.0
                m2 = 0.0
                for j in range(3):
                    m1 += Rd[j, a] * R[j, b]
                    m2 += R[j, a] * Rd[j, b]
                e[k] = 0.5 * (m1 - m2)
            # e_w = w - R^T Rd [0, 0, yaw_rate]
            ew = np.empty(3)
            for k in range(3):
                s = 0.0
                for j in range(3):
                    s += R[j, k] * Rd[j, 2]
                ew[k] = omega_b[i, k] - s * cmd[i, 2]
            acc0 = -gain_r[0] * e[0] - gain_w[0] * ew[0]
            acc1 = -gain_r[1] * e[1] - gain_w[1] * ew[1]
            acc2 = -gain_r[2] * e[2] - gain_w[2] * ew[2]
            for r in range(nr):
                s2 = (acc_to_speed2[r, 0] * acc0 + acc_to_speed2[r, 1] * acc1
                      + acc_to_speed2[r, 2] * acc2 + acc_to_speed2[r, 3] * cmd[i, 3])
                s = math.sqrt(s2) if s2 > 0.0 else 0.0
                speed_cmd[i, r] = s if s < max_speed else max_speed
        # body-frame air velocity: v_b = R^T v_air
        vb0 = R[0, 0] * vel_w[i, 0] + R[1, 0] * vel_w[i, 1] + R[2, 0] * vel_w[i, 2]
        vb1 = R[0, 1] * vel_w[i, 0] + R[1, 1] * vel_w[i, 1] + R[2, 1] * vel_w[i, 2]
        fx = 0.0; fy = 0.0; fz = 0.0
        tx = 0.0; ty = 0.0; tz = 0.0
        px = 0.0; py = 0.0; pz = 0.0
        for r in range(nr):
            prev = rotor_speed[i, r]
            target = speed_cmd[i, r]
            al = alpha_up if target > prev else alpha_down
            sp_ = al * prev + (1.0 - al) * target
            rotor_speed[i, r] = sp_
            thrust = kf * sp_ * sp_
            dx = -sp_ * cd * vb0
            dy = -sp_ * cd * vb1
            out[i, 3 * r] = dx
            out[i, 3 * r + 1] = dy
            out[i, 3 * r + 2] = thrust
            fx += dx; fy += dy; fz += thrust
            # pure torques: drag torque about z, rolling moment from perpendicular airspeed
            pz += -directions[r] * km * thrust
            px += -sp_ * cr * vb0
            py += -sp_ * cr * vb1
            rx, ry, rz = rotor_pos[r, 0], rotor_pos[r, 1], rotor_pos[r, 2]
            tx += ry * thrust - rz * dy
            ty += rz * dx - rx * thrust
            tz += rx * dy - ry * dx
        out[i, o_t] = px; out[i, o_t + 1] = py; out[i, o_t + 2] = pz
        out[i, o_t + 3] = fx; out[i, o_t + 4] = fy; out[i, o_t + 5] = fz
        ttx, tty, ttz = tx + px, ty + py, tz + pz
        out[i, o_t + 6] = ttx; out[i, o_t + 7] = tty; out[i, o_t + 8] = ttz
        for k in range(3):
            out[i, o_t + 9 + k] = R[k, 0] * fx + R[k, 1] * fy + R[k, 2] * fz
            out[i, o_t + 12 + k] = R[k, 0] * ttx + R[k, 1] * tty + R[k, 2] * ttz


def rotor_physics(vehicle: VehicleParams, timestep_s: float) -> np.ndarray:
    """(8,) kernel parameters of a body's rotors: dt, max speed, tau up/down, k_f, k_m, c_d, c_r."""
    return np.array([timestep_s, vehicle.max_rotor_speed_rad_s, vehicle.motor_time_constant_up_s,
                     vehicle.motor_time_constant_down_s, vehicle.rotor_force_constant_n_s2,
                     vehicle.rotor_moment_constant_m, vehicle.rotor_drag_coefficient,
                     vehicle.rolling_moment_coefficient])


def scaled_v_z_gains(config: FlightControllerConfig, vehicle: VehicleParams) -> PIDGains:
    """The v_z PID for ``vehicle``: gains and limits (N) scaled by mass / reference mass."""
    k = vehicle.mass_kg / config.reference_mass_kg
    if k == 1.0:
        return config.v_z
    g = config.v_z
    return replace(g, kp=g.kp * k, ki=g.ki * k, kd=g.kd * k, lower=g.lower * k, upper=g.upper * k)


class FlightController:
    """The low-level stack of N vehicles: v_z and yaw PIDs, RotorS attitude control, motors.

    Call :meth:`update_pids` at ``pid_rate_hz`` with the (noise-free) relative state and
    :meth:`physics_step` every physics step; the latter returns the wrench to apply.
    """

    def __init__(self, vehicle: VehicleParams, n_envs: int, timestep_s: float,
                 config: FlightControllerConfig = FlightControllerConfig(),
                 gravity_m_s2: float = 9.8, true_vehicle: VehicleParams | None = None) -> None:
        """``vehicle`` is the body the controller believes (gains, allocation, hover);
        ``true_vehicle`` (default: the same) the one whose rotors fly (motor lag, constants)."""
        if n_envs < 1:
            raise ConfigError(f"n_envs = {n_envs} must be >= 1")
        if not timestep_s > 0:
            raise ConfigError(f"timestep_s = {timestep_s} must be > 0")
        self.vehicle, self.config, self.n_envs, self.dt = vehicle, config, n_envs, float(timestep_s)
        self.gravity_m_s2 = gravity_m_s2
        inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        alloc = allocation_matrix(vehicle)
        scale = np.diag(np.concatenate([inertia, [1.0]]))
        self._acc_to_speed2 = alloc.T @ np.linalg.inv(alloc @ alloc.T) @ scale
        # RotorS normalises the gains by inertia: angular acceleration gains K / J_ref
        j_ref = np.asarray(config.attitude.reference_inertia_kg_m2, dtype=float)
        self._gains = np.stack([np.asarray(config.attitude.attitude) / j_ref,
                                np.asarray(config.attitude.angular_rate) / j_ref])
        self.true_vehicle = true_vehicle or vehicle
        self._params = np.tile(rotor_physics(self.true_vehicle, self.dt), (n_envs, 1))
        self._directions = np.asarray(vehicle.rotor_directions, dtype=float)
        self._rotor_pos = vehicle.rotor_positions_body_m
        nr = len(vehicle.rotor_angles_rad)
        self.rotor_speed = np.zeros((n_envs, nr))
        self._speed_cmd = np.zeros((n_envs, nr))
        self.cmd = np.zeros((n_envs, 4))  # roll_ref, pitch_ref, yaw_rate_cmd, thrust_cmd
        self.v_z_pid = PID(scaled_v_z_gains(config, vehicle), n_envs)
        self.yaw_pid = PID(config.yaw, n_envs)
        self._out = np.zeros((n_envs, 3 * nr + 15))
        o = 3 * nr
        self._wrench = BodyWrench(self._out[:, :o].reshape(n_envs, nr, 3), self._out[:, o:o + 3],
                                  self._out[:, o + 3:o + 6], self._out[:, o + 6:o + 9],
                                  self._out[:, o + 9:o + 12], self._out[:, o + 12:o + 15])
        self._step_count = 0

    roll_ref = property(lambda self: self.cmd[:, 0])
    pitch_ref = property(lambda self: self.cmd[:, 1])
    yaw_rate_cmd = property(lambda self: self.cmd[:, 2])
    thrust_cmd = property(lambda self: self.cmd[:, 3])

    @property
    def hover_thrust_n(self) -> float:
        return self.vehicle.mass_kg * self.gravity_m_s2

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        nr = self.rotor_speed.shape[1]
        return math.sqrt(self.hover_thrust_n / (nr * self.vehicle.rotor_force_constant_n_s2))

    def reset(self, mask: np.ndarray) -> None:
        """Start the masked vehicles at hover (METHOD.md A23): rotors at hover speed, the v_z
        integrator carrying the hover thrust, the yaw integrator empty."""
        mask = np.asarray(mask, dtype=bool)
        self.rotor_speed[mask] = self.hover_rotor_speed_rad_s
        self._speed_cmd[mask] = self.hover_rotor_speed_rad_s
        self.v_z_pid.reset(mask, integral=self.hover_thrust_n / self.v_z_pid.gains.ki)
        self.yaw_pid.reset(mask)
        self.cmd[mask] = (0.0, 0.0, 0.0, self.hover_thrust_n)

    def set_attitude(self, roll_rad: np.ndarray, pitch_rad: np.ndarray) -> None:
        if not (np.all(np.isfinite(roll_rad)) and np.all(np.isfinite(pitch_rad))):
            raise ConfigError("attitude set-points must be finite (got NaN or inf)")
        self.cmd[:, 0] = roll_rad
        self.cmd[:, 1] = pitch_rad

    def update_pids(self, v_z_ref_m_s: np.ndarray, v_z_m_s: np.ndarray, yaw_rel_ref_rad: np.ndarray,
                    yaw_rel_rad: np.ndarray, dt_s: float) -> None:
        """100 Hz: thrust from the vertical-velocity error, yaw rate from the relative-yaw error.

        ``v_z_m_s`` is the vehicle's vertical velocity relative to the platform (= -rel v_z).
        """
        self.cmd[:, 3] = self.v_z_pid(v_z_ref_m_s - v_z_m_s, dt_s)
        self.cmd[:, 2] = self.yaw_pid(yaw_rel_ref_rad - yaw_rel_rad, dt_s)

    def set_true_vehicle(self, mask: np.ndarray, true_vehicle: VehicleParams) -> None:
        """The masked vehicles' rotors fly ``true_vehicle``'s constants from now on (randomization)."""
        self._params[np.asarray(mask, dtype=bool)] = rotor_physics(true_vehicle, self.dt)

    def physics_step(self, state: VehicleState, air_velocity_m_s: np.ndarray | None = None) -> BodyWrench:
        """Attitude control, motor lag and rotor forces for one physics step.

        ``air_velocity_m_s`` (N, 3): velocity relative to the air, world frame (default: the
        ground velocity, i.e. no wind); rotor drag and rolling moments see it.
        """
        run_att = (self._step_count % self.config.attitude_decimation) == 0
        self._step_count += 1
        vel = state.velocity_m_s if air_velocity_m_s is None else air_velocity_m_s
        _attitude_motor_kernel(state.quaternion_wxyz, state.angular_velocity_rad_s, vel, self.cmd,
                               self.rotor_speed, self._speed_cmd, run_att, self._params, self._gains,
                               self._acc_to_speed2, self._directions, self._rotor_pos, self._out)
        return self._wrench
