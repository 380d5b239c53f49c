"""An emulated autopilot (SITL) backed by any simulator plugin and the core's flight controller.

The vehicle is a :class:`landing.env.SimulatedVehicle` (simulator + platform motion +
flight-controller emulation); this module is the autopilot in front of it, speaking MAVLink 2
by the chosen autopilot's rules (:mod:`._autopilot`):

* HEARTBEAT (1 Hz) with the armed flag and the custom mode; COMMAND_ACK for DO_SET_MODE,
  COMPONENT_ARM_DISARM and SET_MESSAGE_INTERVAL; PARAM_VALUE for PARAM_REQUEST_READ / SET;
  STATUSTEXT on mode changes and refusals.
* SET_ATTITUDE_TARGET: roll and pitch come from the received quaternion (NED/FRD -> ENU/FLU ->
  the RotorS angles), the thrust (0..1 -> N, linear over 24.0 N) and the body yaw rate enter
  the flight-controller emulation as the ``Setpoints.thrust_n`` / ``yaw_rate_rad_s``
  overrides. ArduPilot without GUID_OPTIONS bit 3 reads the thrust as a climb rate.
* Entry rules (PX4 refuses OFFBOARD until set-points streamed > 2 Hz for > 1 s), set-point
  timeout (PX4: offboard-loss failsafe to hold or land after COM_OF_LOSS_T; ArduPilot: level
  attitude and zero climb after 1 s), hold and land modes flown by a position-hold PD on the
  emulation's own v_z PID, land detection and auto-disarm.
* ATTITUDE_TARGET echoes the last accepted SET_ATTITUDE_TARGET.
* The platform is its own MAVLink system (``platform_sysid``, a ground rover) streaming its
  LOCAL_POSITION_NED (origin on the ground under its centre) or LANDING_TARGET (deck centre).

Until the first switch into the external-control mode the vehicle hovers frozen at its start
point (physics and the platform's clock paused, as if the pilot held it perfectly), so a run
starts from exactly the state of an evaluation trial with the same seed; afterwards the
physics runs continuously in real time, or ``speed`` times faster. Stream intervals, timeouts
and stamps (time_boot_ms) are in this emulated time.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np

from landing import PlatformGeometry, Setpoints
from landing.case import get_case
from landing.deploy import hold_attitude, vehicle_max_thrust_n
from landing.env import emulated_vehicle, touchdown_test
from landing.frames import (enu_to_ned, flu_to_frd, quat_enu_flu_to_ned_frd, quat_ned_frd_to_enu_flu,
                            quat_to_euler_zyx, quat_to_rotors)
from landing.rotation import yaw_of
from landing.types import HUMMINGBIRD

from ._autopilot import (ATTITUDE_IGNORE, GUID_OPTIONS_THRUST_BIT, THROTTLE_IGNORE, YAW_RATE_IGNORE, Autopilot,
                         Mode, ardupilot_climb_rate_m_s, rules_for, unit_to_thrust)
from ._link import Link, parse_key

__all__ = ["EmulatedAutopilot"]

TICK_S = 0.01  # the emulation's sensing period: set-points apply and telemetry leaves at 100 Hz
HOLD_KP, HOLD_KD = 1.0, 1.6
FORCE_DISARM = 21196
MSG = {"HEARTBEAT": 0, "ATTITUDE": 30, "LOCAL_POSITION_NED": 32, "ATTITUDE_TARGET": 83, "LANDING_TARGET": 149,
       "ODOMETRY": 331}


class EmulatedAutopilot:
    """The SITL: one vehicle system and one platform system on one MAVLink link."""

    def __init__(self, config: Any, registry: Any, out: Any = None) -> None:
        self.cfg, self.out = config, out if out is not None else sys.stdout
        self.case = get_case(config.case)
        self.rules = rules_for(Autopilot(config.autopilot))
        self.geometry = PlatformGeometry(size_xy_m=self.case.platform_size_m)
        self.veh, self.start_m = emulated_vehicle(registry, simulator=config.simulator, platform=config.platform,
                                                  case=self.case, seed=config.seed, start_m=config.start_m)
        self.max_thrust_n = vehicle_max_thrust_n(HUMMINGBIRD)
        self.link = Link(config.listen, sysid=config.sysid, compid=1, key=parse_key(config.signing_key_hex))
        self.vehicle_mav = self.link.mav
        self.platform_mav = self.link.encoder(config.platform_sysid, 1)
        self.params = dict(self.rules.params)
        if self.rules.autopilot is Autopilot.ARDUPILOT:
            self.params["GUID_OPTIONS"] = float(config.guid_options)
        self.t, self.ticks = 0.0, 0  # emulated time = ticks x 10 ms, exactly (stamps feed the PIDs' dt)
        self.mode, self.armed, self.running_physics, self.frozen = Mode.HOLD, True, False, True
        self.custom_mode = self.rules.custom_mode(Mode.HOLD)
        self.hold_target = self.start_m.copy()
        self.target: dict[str, Any] | None = None  # last accepted SET_ATTITUDE_TARGET
        self.stream_since = self.last_target_t = -math.inf
        self.landed_since: float | None = None
        self.timed_out = False
        default = 1.0 / config.default_rate_hz
        plat_msg = "LANDING_TARGET" if config.platform_stream.value == "landing_target" else "LOCAL_POSITION_NED"
        self.intervals: dict[tuple[int, int], float] = {
            (config.sysid, 0): 1.0, (config.sysid, 32): default, (config.sysid, 30): default,
            (config.sysid, 83): default, (config.platform_sysid, 0): 1.0,
            (config.platform_sysid, MSG[plat_msg]): default}
        if config.odometry:
            self.intervals[(config.sysid, 331)] = default
        self.next_due = {k: 0.0 for k in self.intervals}
        self._landed()  # loads the touchdown kernel now: a first call at the first flying tick stalls it
        self.rejected = 0
        self.behind = 0  # times the loop fell more than 0.25 s behind real time x speed
        self.external_ticks = self.late_ticks = 0
        self.late_at: list[int] = []  # the first late ticks, counted from the start of external control
        self._stop = False

    # ------------------------------------------------------------------ main loop
    def stop(self) -> None:
        """Ask :meth:`run` (in another thread) to return after the current tick."""
        self._stop = True

    def run(self, duration_s: float | None = None) -> None:
        """Serve until ``duration_s`` of emulated time (forever if None), :meth:`stop` or Ctrl-C."""
        wall0 = time.monotonic()
        t_start = self.t
        try:
            while (duration_s is None or self.t - t_start < duration_s) and not self._stop:
                deadline = wall0 + (self.t - t_start + TICK_S) / self.cfg.speed
                while True:
                    self.receive()
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    self.link.wait(left)
                if time.monotonic() - deadline > 0.25:  # the machine cannot keep up: do not try to catch up
                    self.behind += 1
                    wall0 = time.monotonic() - (self.t - t_start + TICK_S) / self.cfg.speed
                self.tick()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def summary(self) -> str:
        return (f"{self.external_ticks} ticks under external control, {self.late_ticks} flew a set-point older "
                f"than one tick (first: {self.late_at}); fell behind real time x{self.cfg.speed:g} {self.behind} times; "
                f"{self.rejected} messages ignored, {self.link.rx_errors} undecodable")

    def close(self) -> None:
        self.link.close()
        self.veh.sim.close()

    def receive(self) -> None:
        for msg in self.link.drain():
            try:
                self.handle(msg)
            except (TypeError, ValueError, OverflowError, AttributeError):
                self.rejected += 1  # a well-framed message with impossible field values

    def tick(self) -> None:
        """One sensing period: autopilot logic, physics, telemetry."""
        if self.mode is Mode.EXTERNAL and self.running_physics:
            self.external_ticks += 1
            # the loop answers every state sample; no answer since the last tick means this tick
            # flies a set-point computed from an older state (the link or the machine is too slow)
            if self.last_target_t < self.t - 1e-9:
                self.late_ticks += 1
                if len(self.late_at) < 5:
                    self.late_at.append(self.external_ticks - 1)
        sp = self._setpoints()
        if self.running_physics:
            self.veh.advance(sp, duration_s=TICK_S)
        elif not self.frozen:
            self.running_physics = True
        self.ticks += 1
        self.t = self.ticks * TICK_S
        self._land_detector()
        self._telemetry()

    # ------------------------------------------------------------------ autopilot logic
    def _setpoints(self) -> Setpoints:
        vs = self.veh.vehicle_state()
        pos, vel = vs.position_m, vs.velocity_m_s
        yaw = yaw_of(vs.quaternion_wxyz)
        if not self.armed:
            return Setpoints(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), thrust_n=np.zeros(1),
                             yaw_rate_rad_s=np.zeros(1))
        if self.mode is Mode.EXTERNAL and self.t - self.last_target_t > self.params.get("COM_OF_LOSS_T", 1.0):
            if self.rules.autopilot is Autopilot.PX4:
                action = Mode.LAND if self.cfg.failsafe.value == "land" else Mode.HOLD
                self._set_mode(self.rules.custom_mode(action), "offboard lost, failsafe")
            else:  # ArduPilot: level attitude, zero climb rate, still in GUIDED_NOGPS
                if not self.timed_out:
                    self.timed_out = True
                    fc = self.veh.fc
                    fc.v_z_pid.reset(integral=float(fc.thrust_cmd[0]) / fc.config.v_z.ki)
                    self._text("attitude target timeout: level, zero climb")
                return Setpoints(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), thrust_n=np.full(1, np.nan),
                                 yaw_rate_rad_s=np.zeros(1))
        if self.mode is Mode.EXTERNAL and self.target is not None:
            tg = self.target
            thrust = np.full(1, tg["thrust_n"])
            v_z = np.zeros(1)
            if tg["climb_m_s"] is not None:
                thrust, v_z = np.full(1, np.nan), np.full(1, tg["climb_m_s"])
            return Setpoints(np.full(1, tg["roll"]), np.full(1, tg["pitch"]), v_z, np.zeros(1), thrust_n=thrust,
                             yaw_rate_rad_s=np.full(1, tg["yaw_rate"]))
        # hold, land, any other mode, or external before the first target: hover on position hold
        roll, pitch = hold_attitude(self.hold_target, pos, vel, yaw, self.case.theta_max_rad, HOLD_KP, HOLD_KD)
        v_z = -self._land_speed() if self.mode is Mode.LAND else 0.0
        return Setpoints(roll, pitch, np.full(1, v_z), np.zeros(1), thrust_n=np.full(1, np.nan),
                         yaw_rate_rad_s=np.zeros(1))

    def _land_speed(self) -> float:
        if self.rules.autopilot is Autopilot.PX4:
            return float(self.params["MPC_LAND_SPEED"])
        return float(self.params["LAND_SPEED"]) / 100.0

    def _landed(self) -> bool:
        vs, ps = self.veh.vehicle_state(), self.veh.platform_state()
        on_ground = vs.position_m[0, 2] - HUMMINGBIRD.collision_bottom_m <= 0.02
        on_deck = bool(touchdown_test(vs, ps, HUMMINGBIRD, self.geometry, tolerance_m=0.02)[0])
        return (on_ground or on_deck) and abs(vs.velocity_m_s[0, 2] - ps.velocity_m_s[0, 2]) < 0.3

    def _land_detector(self) -> None:
        if not (self.armed and self.running_physics and self._landed()):
            self.landed_since = None
            return
        if self.landed_since is None:
            self.landed_since = self.t
        if self.mode is Mode.LAND and self.t - self.landed_since >= 1.0:
            self.armed = False
            self._text("landed: disarmed")

    def _set_mode(self, custom_mode: int, why: str = "") -> None:
        mode, name = self.rules.decode(custom_mode)
        if mode is not Mode.EXTERNAL:
            vs = self.veh.vehicle_state()
            self.hold_target = vs.position_m.copy()
            fc = self.veh.fc  # bumpless: the emulation's v_z PID takes over at the thrust flown now
            fc.v_z_pid.reset(integral=float(fc.thrust_cmd[0]) / fc.config.v_z.ki)
        elif self.frozen:
            self.frozen = False  # physics starts at the next tick
        self.mode, self.custom_mode = mode, custom_mode
        self._text(f"{why}: {name}" if why else f"mode {name}")

    def _text(self, text: str) -> None:
        self.vehicle_mav.statustext_send(6, text.encode()[:50])
        print(f"[sitl t={self.t:7.2f} s] {text}", file=self.out, flush=True)

    # ------------------------------------------------------------------ incoming
    def handle(self, m: Any) -> None:
        kind = m.get_type()
        if m.get_srcSystem() in (self.cfg.sysid, self.cfg.platform_sysid):
            self.rejected += 1  # our own ids echoed back, or a spoofer
            return
        target = getattr(m, "target_system", None)
        ours = target == self.cfg.sysid and getattr(m, "target_component", 1) in (0, 1)
        if kind == "SET_ATTITUDE_TARGET" and ours:
            self._attitude_target(m)
        elif kind == "COMMAND_LONG" and target in (self.cfg.sysid, self.cfg.platform_sysid):
            self._command(m, target)
        elif kind == "SET_MODE" and target == self.cfg.sysid:
            self._command_mode(m.custom_mode)
        elif kind in ("PARAM_REQUEST_READ", "PARAM_SET") and ours:
            self._param(m, kind)
        elif kind not in ("HEARTBEAT",):
            self.rejected += 1

    def _attitude_target(self, m: Any) -> None:
        q = np.asarray(m.q, dtype=float)
        mask = int(m.type_mask)
        values = [*q, m.thrust, m.body_yaw_rate]
        if not all(math.isfinite(v) for v in values) or mask & (ATTITUDE_IGNORE | THROTTLE_IGNORE):
            self.rejected += 1  # attitude and thrust are both needed by this emulation
            return
        norm = float(np.linalg.norm(q))
        if not (0.9 < norm < 1.1 and 0.0 <= m.thrust <= 1.0):
            self.rejected += 1
            return
        roll, pitch, _ = quat_to_rotors(quat_ned_frd_to_enu_flu(q / norm))
        yaw_rate = 0.0 if mask & YAW_RATE_IGNORE else -float(m.body_yaw_rate)  # FRD z is down
        climb = None
        if self.rules.autopilot is Autopilot.ARDUPILOT and not int(self.params["GUID_OPTIONS"]) & GUID_OPTIONS_THRUST_BIT:
            climb = ardupilot_climb_rate_m_s(m.thrust, self.params["WPNAV_SPEED_UP"], self.params["WPNAV_SPEED_DN"])
        if self.t - self.last_target_t > 0.5:  # a gap: the stream starts again (PX4 wants > 2 Hz)
            self.stream_since = self.t
        self.last_target_t = self.t
        self.timed_out = False
        self.target = {"roll": float(roll), "pitch": float(pitch), "yaw_rate": yaw_rate, "climb_m_s": climb,
                       "thrust_n": unit_to_thrust(m.thrust, self.max_thrust_n), "q": [float(c) for c in q / norm],
                       "thrust": float(m.thrust), "body_yaw_rate": float(m.body_yaw_rate), "mask": mask}

    def _ack(self, m: Any, result: int) -> None:
        self.vehicle_mav.command_ack_send(m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _command(self, m: Any, target: int) -> None:
        if not all(math.isfinite(p) for p in (m.param1, m.param2, m.param3)):
            self._ack(m, 2)
            return
        if m.command == 511:  # SET_MESSAGE_INTERVAL
            key = (target, int(m.param1))
            if key not in self.intervals or m.param2 < -1:
                mav = self.platform_mav if target == self.cfg.platform_sysid else self.vehicle_mav
                mav.command_ack_send(m.command, 3, 0, 0, m.get_srcSystem(), m.get_srcComponent())
                return
            self.intervals[key] = math.inf if m.param2 == -1 else (1.0 / self.cfg.default_rate_hz if m.param2 == 0
                                                                     else max(m.param2 / 1e6, TICK_S))
            self.next_due[key] = self.t  # the new rate starts now, not at the old schedule's next slot
            mav = self.platform_mav if target == self.cfg.platform_sysid else self.vehicle_mav
            mav.command_ack_send(m.command, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent())
        elif target != self.cfg.sysid:
            self.platform_mav.command_ack_send(m.command, 3, 0, 0, m.get_srcSystem(), m.get_srcComponent())
        elif m.command == 176:  # DO_SET_MODE
            self._ack(m, self._command_mode(self.rules.mode_from_command(m.param2, m.param3)))
        elif m.command == 400:  # COMPONENT_ARM_DISARM
            if m.param1 >= 0.5:
                self.armed = True
                self._ack(m, 0)
            elif not self.armed or self._landed() or int(m.param2) == FORCE_DISARM:
                if self.armed:
                    self.armed = False
                    self._text("disarmed")
                self._ack(m, 0)
            else:
                self._text("disarm refused: not landed")
                self._ack(m, 2)
        else:
            self._ack(m, 3)

    def _command_mode(self, custom_mode: int) -> int:
        mode, name = self.rules.decode(custom_mode)
        if name.startswith("MODE"):
            return 3
        if mode is Mode.EXTERNAL:
            if not self.armed:
                self._text(f"{name} refused: disarmed")
                return 2
            fresh = self.t - self.last_target_t <= 0.5
            if self.rules.prestream_s and not (fresh and self.t - self.stream_since > self.rules.prestream_s):
                self._text(f"{name} refused: no set-point stream (> 2 Hz for > 1 s)")
                return 2
        if custom_mode != self.custom_mode:
            self._set_mode(custom_mode)
        return 0

    def _param(self, m: Any, kind: str) -> None:
        name = str(m.param_id)
        if name not in self.params:
            return  # autopilots stay silent on unknown parameters
        if kind == "PARAM_SET":
            if not math.isfinite(m.param_value):
                return
            self.params[name] = float(int(m.param_value)) if name == "GUID_OPTIONS" else float(m.param_value)
        index = list(self.params).index(name)
        self.vehicle_mav.param_value_send(name.encode(), self.params[name], 6 if name == "GUID_OPTIONS" else 9,
                                          len(self.params), index)

    # ------------------------------------------------------------------ telemetry
    def _telemetry(self) -> None:
        due = [k for k, nxt in self.next_due.items() if self.t + 1e-9 >= nxt]
        for key in due:
            interval = self.intervals[key]
            self.next_due[key] = self.t + interval if math.isfinite(interval) else math.inf
        # platform first, vehicle position last: a deploy loop that samples on LOCAL_POSITION_NED
        # then has every part of this tick
        for key in sorted(due, key=lambda k: (k[0] == self.cfg.sysid, k[1] == 32)):
            self._send(*key)

    def _send(self, sysid: int, msg_id: int) -> None:
        ms, us = self.ticks * 10 & 0xFFFFFFFF, self.ticks * 10_000
        vs, ps = self.veh.vehicle_state(), self.veh.platform_state()
        if sysid == self.cfg.platform_sysid:
            mav = self.platform_mav
            p, v = enu_to_ned(ps.position_m[0]), enu_to_ned(ps.velocity_m_s[0])
            if msg_id == 0:
                mav.heartbeat_send(10, 0, 0, 0, 4)  # GROUND_ROVER, GENERIC autopilot, ACTIVE
            elif msg_id == 32:
                mav.local_position_ned_send(ms, *p, *v)
            elif msg_id == 149:
                deck = enu_to_ned(ps.position_m[0] + np.array([0.0, 0.0, self.geometry.top_height_m]))
                mav.landing_target_send(us, 0, 1, 0.0, 0.0, 0.0, 0.0, 0.0, *deck,
                                        [1.0, 0.0, 0.0, 0.0], 2, 1)
            return
        mav = self.vehicle_mav
        p, v = enu_to_ned(vs.position_m[0]), enu_to_ned(vs.velocity_m_s[0])
        q_ned = quat_enu_flu_to_ned_frd(vs.quaternion_wxyz[0])
        w = flu_to_frd(vs.angular_velocity_rad_s[0])
        if msg_id == 0:
            base = 1 | (128 if self.armed else 0)  # CUSTOM_MODE_ENABLED | SAFETY_ARMED
            mav.heartbeat_send(2, self.rules.mav_autopilot, base, self.custom_mode, 4 if self.armed else 3)
        elif msg_id == 32:
            mav.local_position_ned_send(ms, *p, *v)
        elif msg_id == 30:
            r, pt, y = quat_to_euler_zyx(q_ned)
            mav.attitude_send(ms, float(r), float(pt), float(y), *w)
        elif msg_id == 331:
            nan21 = [math.nan] + [0.0] * 20
            mav.odometry_send(us, 1, 1, *p, list(q_ned), *v, *w, nan21, nan21, 0, 0, 100)
        elif msg_id == 83 and self.target is not None:
            tg = self.target
            mav.attitude_target_send(ms, tg["mask"], tg["q"], 0.0, 0.0, tg["body_yaw_rate"], tg["thrust"])
