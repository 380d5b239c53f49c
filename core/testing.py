"""Conformance checks for plugin authors (and for the in-tree plugins, through the registry).

Each ``check_*`` builds the component, exercises it the way the core does, and raises
:class:`ConformanceError` naming what is wrong; on success it returns the measured figures.

    from landing.registry import build_registry
    from landing.testing import check_simulator
    check_simulator(build_registry().get("simulator", "mysim"))
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
import time
from typing import Any, Callable

import numpy as np

from .case import TrainingCase, get_case
from .errors import PluginError
from .rotation import quat_to_matrix
from .types import (
    HUMMINGBIRD,
    MAX_DECK_TILT_DEG,
    PlatformGeometry,
    PlatformState,
    RelativeState,
    Setpoints,
    VehicleParams,
    VehicleState,
    deck_tilt_deg,
)
from .vehicle.rigid_body import RigidBody
from .vehicle.simulated import SimulatedVehicle, VehicleConfig

__all__ = ["ConformanceError", "SitlProcess", "check_simulator", "check_platform_motion", "check_discretizer",
           "check_agent", "check_controller", "check_vehicle_io", "check_flight_controller", "free_udp_port",
           "step_response", "wait_for", "WithoutCompiledStep"]


class WithoutCompiledStep:
    """A simulator seen without its fused step (the ``compiled_step`` feature): the core then
    runs its generic per-step loop on it, for tests and benchmarks that compare the two paths."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.n_envs, self.timestep_s = inner, inner.n_envs, inner.timestep_s
        self.features = inner.features - {"compiled_step"}

    def __getattr__(self, name: str) -> Any:
        if name == "compiled_step":
            raise AttributeError(name)
        return getattr(self.inner, name)


def wait_for(what: str, ok: Callable[[], Any], timeout_s: float = 10.0, poll_s: float = 0.05) -> Any:
    """Poll ``ok()`` until it returns something truthy and return that; an AssertionError naming
    ``what`` after ``timeout_s`` (for tests of clients talking to ``landing sitl``)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = ok()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def free_udp_port() -> int:
    """A UDP port on the loopback interface that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class SitlProcess:
    """``landing sitl ARGS`` in a subprocess, for tests of MAVLink scripts and ground stations:
    started and waited for (its ``landing sitl:`` line), its output kept, stopped by :meth:`close`.

        with SitlProcess("--autopilot", "ardupilot", "--listen", f"udpin:127.0.0.1:{port}") as sitl:
            ...  # connect a client to udpout:127.0.0.1:PORT
            assert sitl.said("mode GUIDED")
    """

    def __init__(self, *args: str, start_timeout_s: float = 90.0) -> None:
        cmd = [sys.executable, "-c", "from landing.cli import main; main()", "sitl", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        if not self.ready.wait(start_timeout_s):
            self.close()
            raise RuntimeError("landing sitl did not start:\n" + "".join(self.lines))

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            if line.startswith("landing sitl:"):
                self.ready.set()

    def said(self, text: str) -> bool:
        """Whether the SITL printed a line containing ``text`` so far."""
        return any(text in line for line in self.lines)

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        time.sleep(0.05)  # let the reader thread take the last lines

    def __enter__(self) -> SitlProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class ConformanceError(PluginError, AssertionError):
    """A component violates its contract; the message names the check and the measured value."""


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConformanceError(message)


def _vehicle(component: Any, motion: Any, n: int, case: TrainingCase, rate_hz: float | None = None,
             config: Any = None, vconfig: VehicleConfig = VehicleConfig(), seed: int = 0,
             flight_controller: Any = None, fc_config: Any = None, workdir: Any = None,
             vehicle: VehicleParams = HUMMINGBIRD) -> SimulatedVehicle:
    """``component``: a simulator Component, or None for the core's reference rigid body;
    ``flight_controller``: a flight-controller Component, or None for the RotorS emulation;
    ``vehicle``: the body flown (default the Hummingbird)."""
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    if component is None:
        sim = RigidBody(vehicle, n, vconfig.timestep_s, vconfig.gravity_m_s2)
    else:
        sim = component.build(config, n_envs=n, vehicle=vehicle, platform=geometry,
                              timestep_s=vconfig.timestep_s, gravity_m_s2=vconfig.gravity_m_s2, seed=seed)
    fc = None
    if flight_controller is not None:
        fc = flight_controller.build(fc_config, n_envs=n, vehicle=vehicle, timestep_s=vconfig.timestep_s,
                                     gravity_m_s2=vconfig.gravity_m_s2, seed=seed, workdir=workdir)
    return SimulatedVehicle(sim, motion, vehicle=vehicle, platform=geometry,
                            agent_rate_hz=rate_hz or case.f_ag_hz, config=vconfig, seed=seed, flight_controller=fc)


class _Fixed:
    """A platform at a fixed place, or moving at constant velocity (for the checks)."""

    def __init__(self, n: int, velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.n, self.v, self.o = n, np.asarray(velocity_m_s, float), np.asarray(offset_m, float)

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)[..., None]
        pos = self.o + self.v * t
        return PlatformState(pos, np.broadcast_to(self.v, pos.shape).copy(), np.zeros(pos.shape))


def step_response(component: Any, pitch_deg: float = 10.0, duration_s: float = 1.0, config: Any = None,
                  vconfig: VehicleConfig = VehicleConfig(), flight_controller: Any = None, fc_config: Any = None,
                  workdir: Any = None, vehicle: VehicleParams = HUMMINGBIRD) -> tuple[np.ndarray, np.ndarray]:
    """Measured pitch (rad) after a pitch set-point step from hover, sampled every physics step.

    ``component``: the simulator Component (None: the core's reference rigid body);
    ``flight_controller``: a flight-controller Component (None: the RotorS emulation);
    ``vehicle``: the body flown.
    """
    case = get_case("simulation-rpm1.6")
    veh = _vehicle(component, _Fixed(1, offset_m=(50.0, 0.0, 0.0)), 1, case, config=config, vconfig=vconfig,
                   flight_controller=flight_controller, fc_config=fc_config, workdir=workdir, vehicle=vehicle)
    try:
        veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, 4.0]]), 0.0, Setpoints.hold(1, 0.0, 0.0))
        sp = Setpoints.hold(1, 0.0, 0.0)
        sp.pitch_rad[:] = math.radians(pitch_deg)
        veh.set_setpoints(sp)
        steps = int(round(duration_s / veh.dt))
        pitch, t = np.zeros(steps), np.arange(1, steps + 1) * veh.dt
        for k in range(steps):
            veh.advance(duration_s=veh.dt)
            r = quat_to_matrix(veh.vehicle_state().quaternion_wxyz[0])
            pitch[k] = math.asin(np.clip(r[0, 2], -1, 1))
        return t, pitch
    finally:
        veh.sim.close()
        veh.fc.close()


def check_simulator(component: Any, config: Any = None, hover_s: float = 10.0,
                    vehicle: VehicleParams = HUMMINGBIRD) -> dict[str, float]:
    """The simulator behaves like a rigid body under the core's flight-controller emulation.

    Checks: hover holds altitude within 2 cm for ``hover_s``; a 10 deg pitch step rises like
    the RotorS loop (second order, omega_n ~10 rad/s, zeta ~0.7: 10-90 % rise 0.08-0.30 s,
    overshoot < 25 %); at constant pitch the horizontal acceleration is g tan(pitch) within 5 %
    (measured near zero speed, before rotor drag matters); the platform follows its motion law
    within 1 mm; the same inputs give the same trajectory; a vertical descent onto the platform
    is detected as touchdown at the platform top; with the "contact" feature, a vehicle resting
    on a moving platform is carried and the engine reports the contact; with "contact_force",
    ``contact_forces()`` gives its weight within 10 %. ``vehicle``: the body
    flown (and believed by the flight controller); default the RotorS Hummingbird.
    """
    case = get_case("simulation-rpm1.6")
    out: dict[str, float] = {}
    # hover
    veh = _vehicle(component, _Fixed(2, offset_m=(50.0, 0.0, 0.0)), 2, case, config=config, vehicle=vehicle)
    try:
        _require(veh.sim.n_envs == 2, f"n_envs is {veh.sim.n_envs}, 2 were asked for")
        start = np.array([[0.0, 0.0, 4.0], [1.0, -1.0, 3.0]])
        veh.reset(np.ones(2, bool), start, 0.0, Setpoints.hold(2, 0.0, 0.0))
        dev = 0.0
        for _ in range(int(hover_s * case.f_ag_hz)):
            veh.advance()
            dev = max(dev, float(np.abs(veh.vehicle_state().position_m - start).max()))
        out["hover_max_deviation_m"] = dev
        _require(dev < 0.02, f"hover drifted {dev:.4f} m from its start within {hover_s} s (limit 0.02 m)")
    finally:
        veh.sim.close()
    # pitch step response
    t, pitch = step_response(component, 10.0, 1.0, config, vehicle=vehicle)
    target = math.radians(10.0)
    rise = t[np.argmax(pitch >= 0.9 * target)] - t[np.argmax(pitch >= 0.1 * target)]
    overshoot = pitch.max() / target - 1.0
    out.update(pitch_rise_10_90_s=float(rise), pitch_overshoot=float(overshoot), pitch_final_rad=float(pitch[-1]))
    _require(0.08 <= rise <= 0.30, f"pitch 10-90 % rise time {rise:.3f} s outside 0.08-0.30 s")
    _require(overshoot < 0.25, f"pitch overshoot {overshoot:.1%} above 25 %")
    _require(abs(pitch[-1] - target) < math.radians(1.0), f"pitch settles at {math.degrees(pitch[-1]):.2f} deg, not 10")
    # horizontal acceleration at constant pitch, from rest, before drag builds up
    veh = _vehicle(component, _Fixed(1, offset_m=(50.0, 0.0, 0.0)), 1, case, config=config, vehicle=vehicle)
    try:
        veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, 4.0]]), 0.0, Setpoints.hold(1, 0.0, 0.0))
        sp = Setpoints.hold(1, 0.0, 0.0)
        sp.pitch_rad[:] = target
        veh.advance(sp, duration_s=0.5)
        v0 = veh.vehicle_state().velocity_m_s[0, 0]
        r = quat_to_matrix(veh.vehicle_state().quaternion_wxyz[0])
        theta = math.asin(np.clip(r[0, 2], -1, 1))
        veh.advance(sp, duration_s=0.2)
        acc = (veh.vehicle_state().velocity_m_s[0, 0] - v0) / 0.2
        expected = veh.config.gravity_m_s2 * math.tan(theta)
        # rotor drag at hover, n c_d w_hover / m in 1/s (Hummingbird: 0.146 N per m/s, METHOD.md 9)
        n_rotors = len(vehicle.rotor_angles_rad)
        w_hover = math.sqrt(vehicle.mass_kg * veh.config.gravity_m_s2 / (n_rotors * vehicle.rotor_force_constant_n_s2))
        drag = n_rotors * vehicle.rotor_drag_coefficient * w_hover / vehicle.mass_kg * (v0 + 0.1 * acc)
        out.update(accel_at_pitch_m_s2=float(acc), g_tan_pitch_m_s2=float(expected))
        _require(abs(acc + drag - expected) <= 0.05 * expected,
                 f"horizontal acceleration {acc:.3f} m/s^2 (+{drag:.3f} rotor drag) vs g tan(pitch) {expected:.3f}")
    finally:
        veh.sim.close()
    # platform follows the law; determinism
    trajectories = []
    for _ in range(2):
        motion = _Periodic(2)
        veh = _vehicle(component, motion, 2, case, config=config, vehicle=vehicle)
        try:
            veh.reset(np.ones(2, bool), np.array([[0.5, 0.0, 2.0], [-1.0, 1.0, 2.5]]), 0.0,
                      Setpoints.hold(2, -0.1, math.pi / 4))
            sp = Setpoints.hold(2, -0.1, math.pi / 4)
            sp.pitch_rad[:] = [0.05, -0.05]
            sp.roll_rad[:] = [0.02, 0.0]
            err, rows = 0.0, []
            for _ in range(int(3 * case.f_ag_hz)):
                veh.advance(sp)
                plat_engine = getattr(veh.sim, "platform_position_m", None)
                if callable(plat_engine):
                    err = max(err, float(np.abs(plat_engine() - veh.platform_state().position_m).max()))
                rows.append(veh.vehicle_state().position_m.copy())
            trajectories.append(np.array(rows))
            out["platform_tracking_error_m"] = err
            _require(err <= 1e-3, f"platform deviates {err * 1000:.2f} mm from its motion law (limit 1 mm)")
        finally:
            veh.sim.close()
    diff = float(np.abs(trajectories[0] - trajectories[1]).max())
    _require(diff == 0.0 or diff < 1e-9, f"same inputs gave trajectories {diff:.3g} m apart")
    # vertical descent onto a static platform: touchdown at the platform top
    veh = _vehicle(component, _Fixed(1), 1, case, config=config, vehicle=vehicle)
    try:
        veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, 1.0]]), 0.0, Setpoints.hold(1, -0.3, 0.0))
        for _ in range(int(6 * case.f_ag_hz)):
            veh.advance()
            if veh.touchdown.happened[0]:
                break
        _require(bool(veh.touchdown.happened[0]), "no touchdown detected descending onto a static platform")
        z_td = veh.touchdown.vehicle_position_m[0, 2]
        expected_z = 0.305 + vehicle.collision_bottom_m
        out["touchdown_height_m"] = float(z_td)
        _require(abs(z_td - expected_z) < 0.01, f"touchdown at z = {z_td:.3f} m, platform top + box half "
                                                 f"height is {expected_z:.3f} m")
    finally:
        veh.sim.close()
    if "contact" in veh.sim.features:
        out.update(_check_carried(component, case, config, vehicle))
    return out


class _Periodic:
    def __init__(self, n: int) -> None:
        self.n = n

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)
        pos, vel, acc = np.zeros(t.shape + (3,)), np.zeros(t.shape + (3,)), np.zeros(t.shape + (3,))
        pos[..., 0], vel[..., 0], acc[..., 0] = 2 * np.sin(0.8 * t), 1.6 * np.cos(0.8 * t), -1.28 * np.sin(0.8 * t)
        return PlatformState(pos, vel, acc)


def _check_carried(component: Any, case: TrainingCase, config: Any, vehicle: VehicleParams = HUMMINGBIRD
                   ) -> dict[str, float]:
    motion = _Fixed(1, velocity_m_s=(1.0, 0.0, 0.0))
    veh = _vehicle(component, motion, 1, case, config=config, vehicle=vehicle)
    try:
        z_rest = 0.305 + vehicle.collision_bottom_m + 0.002
        veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, z_rest]]), 0.0, Setpoints.hold(1, -0.5, 0.0))
        sp = Setpoints.hold(1, -0.5, 0.0)
        sp.thrust_n = np.zeros(1)  # motors off: the vehicle rests on the platform
        veh.advance(sp, duration_s=1.5)
        v = veh.vehicle_state().velocity_m_s[0, 0]
        _require(abs(v - 1.0) < 0.05, f"a vehicle resting on a platform moving at 1 m/s moves at {v:.3f} m/s")
        _require(bool(veh.touchdown.engine_contact[0]), "the engine reported no contact for a vehicle resting "
                                                        "on the platform")
        out = {"carried_speed_m_s": float(v)}
        if "contact_force" in veh.sim.features:  # resting: the deck carries the weight
            force = float(np.asarray(veh.sim.contact_forces())[0])
            weight = vehicle.mass_kg * veh.config.gravity_m_s2
            out["resting_contact_force_n"] = force
            _require(abs(force - weight) <= 0.1 * weight, f"contact_forces() gives {force:.2f} N for a vehicle "
                                                          f"resting on the platform, its weight is {weight:.2f} N")
        return out
    finally:
        veh.sim.close()


def check_platform_motion(component: Any, case: TrainingCase | None = None, config: Any = None, *,
                          registry: Any = None, max_tilt_deg: float = MAX_DECK_TILT_DEG) -> dict[str, float]:
    """The platform-motion contract (docs/PLUGINS.md, "Platform motions").

    Every motion: shapes (..., N, 3) for times (..., N); velocity and acceleration are the time
    derivatives of position (central differences, z included); a ``reset(mask, rng)`` leaves the
    unmasked environments exactly as they were. A 6-DoF motion (``quaternion_wxyz`` given) also:
    unit quaternions of shape (..., N, 4); ``angular_velocity_rad_s`` (world frame) equal to
    2 dq/dt q* (central differences); the deck's tilt (its normal from world z) within
    ``max_tilt_deg``. A level motion (both None) passes as before. ``registry`` goes into the
    factory's context (a motion that composes another one builds it there).
    """
    case = case or get_case("simulation-rpm1.6")
    n = 3
    context: dict[str, Any] = {"n_envs": n, "case": case}
    if registry is not None:
        context["registry"] = registry
    motion = component.build(config, **context)
    rng = np.random.default_rng(0)
    if hasattr(motion, "reset"):
        motion.reset(np.ones(n, bool), rng)
    t = np.linspace(0.0, 20.0, 401)[:, None] * np.ones(n)
    s = motion.state(t)
    _require(s.position_m.shape == (401, n, 3), f"state() shape {s.position_m.shape}, expected (401, {n}, 3)")
    h = 1e-4
    sp, sm = motion.state(t + h), motion.state(t - h)
    dv = float(np.abs((sp.position_m - sm.position_m) / (2 * h) - s.velocity_m_s).max())
    da = float(np.abs((sp.velocity_m_s - sm.velocity_m_s) / (2 * h) - s.acceleration_m_s2).max())
    _require(dv < 1e-5, f"velocity differs from d(position)/dt by {dv:.3g} m/s")
    _require(da < 1e-5, f"acceleration differs from d(velocity)/dt by {da:.3g} m/s^2")
    _require(bool(np.all(np.isfinite(s.position_m))), "non-finite platform position")
    out = {"velocity_error_m_s": dv, "acceleration_error_m_s2": da}
    if s.quaternion_wxyz is None:
        _require(s.angular_velocity_rad_s is None or not np.any(s.angular_velocity_rad_s),
                 "angular_velocity_rad_s is non-zero but quaternion_wxyz is None (a level deck cannot rotate)")
    else:
        out.update(_check_attitude(s, sp, sm, h, n, max_tilt_deg))
    if hasattr(motion, "reset"):
        out.update(_check_reset(motion, t, s, n))
    return out


def _check_attitude(s: PlatformState, sp: PlatformState, sm: PlatformState, h: float, n: int,
                    max_tilt_deg: float) -> dict[str, float]:
    q = np.asarray(s.quaternion_wxyz, dtype=float)
    _require(q.shape == (401, n, 4), f"quaternion_wxyz shape {q.shape}, expected (401, {n}, 4)")
    _require(bool(np.all(np.isfinite(q))), "non-finite deck quaternion")
    norm = float(np.abs(np.linalg.norm(q, axis=-1) - 1.0).max())
    _require(norm < 1e-9, f"deck quaternions are not unit: |q| differs from 1 by {norm:.3g}")
    qp, qm = np.asarray(sp.quaternion_wxyz, dtype=float), np.asarray(sm.quaternion_wxyz, dtype=float)
    qm = np.where((np.sum(qp * qm, -1) < 0)[..., None], -qm, qm)  # q and -q are one rotation
    dq = (qp - qm) / (2 * h)
    # omega (world) = 2 dq/dt * conj(q), the vector part
    w, v = q[..., :1], -q[..., 1:]
    dw, dvec = dq[..., :1], dq[..., 1:]
    omega_fd = 2 * (dw * v + w * dvec + np.cross(dvec, v))
    if s.angular_velocity_rad_s is None:
        spin = float(np.abs(omega_fd).max())
        _require(spin < 1e-6, f"the deck rotates ({spin:.3g} rad/s from d(quaternion)/dt) but "
                              f"angular_velocity_rad_s is None")
        dw_err = spin
    else:
        omega = np.asarray(s.angular_velocity_rad_s, dtype=float)
        _require(omega.shape == (401, n, 3), f"angular_velocity_rad_s shape {omega.shape}, expected (401, {n}, 3)")
        dw_err = float(np.abs(omega_fd - omega).max())
        _require(dw_err < 1e-5, f"angular velocity differs from 2 dq/dt q* (world frame) by {dw_err:.3g} rad/s")
    tilt = float(deck_tilt_deg(q).max())
    _require(tilt <= max_tilt_deg + 1e-9, f"the deck tilts {tilt:.2f} deg, beyond the {max_tilt_deg:g} deg "
                                          f"the simulators' contacts are tested for")
    return {"angular_velocity_error_rad_s": dw_err, "max_tilt_deg": tilt}


def _check_reset(motion: Any, t: np.ndarray, before: PlatformState, n: int) -> dict[str, float]:
    mask = np.zeros(n, bool)
    mask[1] = True
    motion.reset(mask, np.random.default_rng(1))
    after = motion.state(t)
    keep = ~mask
    for name in ("position_m", "velocity_m_s", "acceleration_m_s2", "quaternion_wxyz", "angular_velocity_rad_s"):
        a, b = getattr(before, name), getattr(after, name)
        if a is None and b is None:
            continue
        _require(a is not None and b is not None, f"reset() changed whether {name} is given")
        _require(bool(np.array_equal(np.asarray(a)[:, keep], np.asarray(b)[:, keep])),
                 f"reset(mask) changed {name} of an environment outside the mask")
    moved = float(np.abs(np.asarray(after.position_m)[:, mask] - np.asarray(before.position_m)[:, mask]).max())
    return {"reset_change_m": moved}


def check_discretizer(component: Any, case: TrainingCase | None = None, config: Any = None) -> dict[str, int]:
    """States are integer tuples inside ``state_shape`` for any normalised observation."""
    case = case or get_case("simulation-rpm1.6")
    disc = component.build(config, case=case)
    rng = np.random.default_rng(0)
    n = 2000
    obs = rng.uniform(-1, 1, (3, n))
    obs[:, :10] = [[-1, 1, 0, 1, -1, 0.5, -0.5, 1e-9, 0.2, 1]] * 3
    idx = rng.integers(0, disc.state_shape[-1], n)
    for latest in range(disc.n_steps):
        s = disc.discretize(obs[0], obs[1], obs[2], idx, latest)
        _require(s.shape == (n, len(disc.state_shape)), f"discretize returned shape {s.shape}")
        _require(bool(np.all((s >= 0) & (s < np.asarray(disc.state_shape)))), "a state index is out of range")
        _require(bool(np.all(s[:, 0] <= latest)), "a state's curriculum step exceeds the latest step")
    return {"states_per_step": int(np.prod(disc.state_shape[1:]))}


def check_agent(component: Any, case: TrainingCase | None = None, discretizer: Any = None,
                config: Any = None, path: Any = None) -> dict[str, int]:
    """Actions are valid, updates change the acted-on values, save/load round-trips."""
    case = case or get_case("simulation-rpm1.6")
    agent = component.build(config, case=case, discretizer=discretizer, seed=0)
    shape = discretizer.state_shape
    rng = np.random.default_rng(0)
    s = np.stack([rng.integers(0, k, 64) for k in shape], axis=1)
    a = agent.act(s, 1.0, rng)
    _require(a.shape == (64,) and bool(np.all((a >= 0) & (a < case.n_actions))), "act() returned invalid actions")
    before = {k: v.copy() for k, v in agent.state_dict().items()}
    agent.update(s, a, np.ones(64), s, np.ones(64, bool), rng)
    _require(any(not np.array_equal(before[k], v) for k, v in agent.state_dict().items()), "update() changed nothing")
    if path is not None:
        agent.save(path)
        loaded = component.factory.load(path)
        for k, v in agent.state_dict().items():
            _require(np.array_equal(loaded.state_dict()[k], v), f"save/load changed '{k}'")
    return {"actions": case.n_actions}


def check_controller(component: Any, case: TrainingCase | None = None, config: Any = None) -> dict[str, float]:
    """Returns finite set-points of the right shape and attitudes within the case's theta_max."""
    case = case or get_case("simulation-rpm1.6")
    n = 16
    ctrl = component.build(config, case=case, n_envs=n)
    _require(getattr(ctrl, "rate_hz", 0) > 0, "controller has no positive rate_hz")
    ctrl.reset(np.ones(n, bool))
    rng = np.random.default_rng(0)
    sp = Setpoints.hold(n, case.v_z_ref_m_s, case.eval_yaw_rel_rad)
    worst = 0.0
    for _ in range(50):
        rel = RelativeState(rng.uniform(-4, 4, (n, 3)), rng.uniform(-3, 3, (n, 3)), rng.uniform(-1, 1, (n, 3)),
                            rng.uniform(-1, 1, n), np.zeros(n))
        sp = ctrl(rel, sp)
        for name in ("roll_rad", "pitch_rad", "v_z_m_s", "yaw_rel_rad"):
            v = np.asarray(getattr(sp, name))
            _require(v.shape == (n,) and bool(np.all(np.isfinite(v))), f"set-point {name} is not a finite ({n},) array")
        worst = max(worst, float(np.abs(sp.roll_rad).max()), float(np.abs(sp.pitch_rad).max()))
    _require(worst <= case.theta_max_rad + 1e-9, f"attitude set-point {math.degrees(worst):.2f} deg exceeds "
                                                 f"theta_max {math.degrees(case.theta_max_rad):.2f} deg")
    return {"max_attitude_rad": worst}


def check_vehicle_io(make: Callable[[], Any], steps: int = 20) -> dict[str, float]:
    """``read()`` returns consistent states with a non-decreasing time stamp; ``write()`` accepts set-points."""
    io = make()
    try:
        last = -math.inf
        for _ in range(steps):
            vs, ps, t = io.read()
            _require(isinstance(vs, VehicleState) and isinstance(ps, PlatformState), "read() must return states")
            _require(vs.position_m.shape[-1] == 3 and vs.quaternion_wxyz.shape[-1] == 4, "state shapes are wrong")
            _require(t >= last, f"time stamp went backwards ({t} < {last})")
            last = t
            io.write(Setpoints.hold(vs.position_m.shape[0], -0.1, math.pi / 4))
        return {"last_time_s": float(last)}
    finally:
        io.close()


def check_flight_controller(component: Any, config: Any = None, *, simulator: Any = None, sim_config: Any = None,
                            workdir: Any = None, hover_s: float = 5.0, hover_tolerance_m: float = 0.05,
                            rise_s: tuple[float, float] = (0.03, 0.40), max_overshoot: float = 0.30,
                            settle_tolerance_deg: float = 1.5) -> dict[str, float]:
    """A flight controller holds hover, follows a pitch step and repeats itself.

    Flown on ``simulator`` (a simulator Component; None: the core's reference rigid body
    :class:`landing.rigid_body.RigidBody`) below the core's v_z and yaw PIDs, one vehicle.
    Checks: the wrench and rotor speeds have the documented shapes; a 5 m/s head wind (air
    velocity) gives rotor drag against it; hovering from a reset at 4 m for ``hover_s`` stays
    within ``hover_tolerance_m`` of the start and 2 deg of level; a 10 deg pitch set-point
    step rises (10-90 %) within ``rise_s``, overshoots less than ``max_overshoot`` and is
    within ``settle_tolerance_deg`` of 10 deg after 1.5 s; two builds given the same inputs
    fly the same step response (within 1e-9 rad). Returns the measured figures.
    """
    from .types import FlightController

    case = get_case("simulation-rpm1.6")
    out: dict[str, float] = {}
    vconfig = VehicleConfig()
    # shapes and air velocity, on the bare component
    fcs = [component.build(config, n_envs=1, vehicle=HUMMINGBIRD, timestep_s=vconfig.timestep_s,
                           gravity_m_s2=vconfig.gravity_m_s2, seed=0, workdir=workdir) for _ in range(2)]
    try:
        _require(isinstance(fcs[0], FlightController), "the component does not satisfy landing.FlightController "
                                                        "(n_envs, timestep_s, rotor_speed, reset, step, close)")
        cmd = np.array([[0.0, 0.0, 0.0, HUMMINGBIRD.mass_kg * vconfig.gravity_m_s2]])
        drag = []
        for fc, wind in zip(fcs, (0.0, 5.0)):
            fc.reset(np.ones(1, bool))
            for _ in range(50):
                state = VehicleState.at_rest(np.array([[0.0, 0.0, 4.0]]))
                w = fc.step(state, cmd, np.array([[wind, 0.0, 0.0]]))
            _require(w.rotor_forces_body_n.shape == (1, len(HUMMINGBIRD.rotor_angles_rad), 3)
                     and w.force_body_n.shape == (1, 3) and w.torque_body_nm.shape == (1, 3),
                     "the wrench arrays do not have the shapes (N, n_rotors, 3), (N, 3), (N, 3)")
            _require(np.asarray(fc.rotor_speed).shape == (1, len(HUMMINGBIRD.rotor_angles_rad)),
                     "rotor_speed must be an (N, n_rotors) array")
            drag.append(float(w.force_body_n[0, 0]))
        out["rotor_drag_5_m_s_n"] = drag[1] - drag[0]
        _require(drag[1] < drag[0] - 1e-4, f"a 5 m/s air velocity along +x changed the x force by "
                                           f"{drag[1] - drag[0]:.2e} N; rotor drag must oppose it")
    finally:
        for fc in fcs:
            fc.close()
    # hover
    veh = _vehicle(simulator, _Fixed(1, offset_m=(50.0, 0.0, 0.0)), 1, case, config=sim_config,
                   flight_controller=component, fc_config=config, workdir=workdir)
    try:
        start = np.array([[0.0, 0.0, 4.0]])
        veh.reset(np.ones(1, bool), start, 0.0, Setpoints.hold(1, 0.0, 0.0))
        dev = tilt = 0.0
        for _ in range(int(hover_s * case.f_ag_hz)):
            veh.advance()
            vs = veh.vehicle_state()
            dev = max(dev, float(np.abs(vs.position_m - start).max()))
            tilt = max(tilt, math.degrees(math.acos(np.clip(quat_to_matrix(vs.quaternion_wxyz[0])[2, 2], -1, 1))))
        out.update(hover_max_deviation_m=dev, hover_max_tilt_deg=tilt)
        _require(dev < hover_tolerance_m, f"hover drifted {dev:.4f} m within {hover_s} s "
                                          f"(limit {hover_tolerance_m} m)")
        _require(tilt < 2.0, f"hover tilted {tilt:.2f} deg (limit 2 deg)")
    finally:
        veh.sim.close()
        veh.fc.close()
    # pitch step, twice
    runs = [step_response(simulator, 10.0, 1.5, sim_config, flight_controller=component, fc_config=config,
                          workdir=workdir) for _ in range(2)]
    t, pitch = runs[0]
    target = math.radians(10.0)
    rise = float(t[np.argmax(pitch >= 0.9 * target)] - t[np.argmax(pitch >= 0.1 * target)])
    overshoot = float(pitch.max() / target - 1.0)
    out.update(pitch_rise_10_90_s=rise, pitch_overshoot=overshoot, pitch_final_deg=math.degrees(pitch[-1]))
    _require(pitch.max() >= 0.9 * target and rise_s[0] <= rise <= rise_s[1],
             f"pitch 10-90 % rise time {rise:.3f} s outside {rise_s[0]}-{rise_s[1]} s")
    _require(overshoot < max_overshoot, f"pitch overshoot {overshoot:.1%} above {max_overshoot:.0%}")
    _require(abs(math.degrees(pitch[-1]) - 10.0) < settle_tolerance_deg,
             f"pitch is {math.degrees(pitch[-1]):.2f} deg after 1.5 s, not 10 +- {settle_tolerance_deg}")
    diff = float(np.abs(runs[0][1] - runs[1][1]).max())
    out["repeat_difference_rad"] = diff
    _require(diff < 1e-9, f"the same inputs gave pitch responses {diff:.3g} rad apart")
    return out
