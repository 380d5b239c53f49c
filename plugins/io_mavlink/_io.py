"""The ``mavlink`` vehicle I/O: a real (or SITL) autopilot as a :class:`landing.deploy.DeployIO`.

Reads the vehicle state from LOCAL_POSITION_NED + ATTITUDE (or ODOMETRY) of the vehicle's
system and component, the platform state from a second MAVLink system (its
LOCAL_POSITION_NED) or from LANDING_TARGET, and sends the deploy loop's set-points as
SET_ATTITUDE_TARGET. Everything from other ids, non-finite values and undecodable frames is
counted and ignored. All frame conversions are :mod:`landing.frames`.

Clock: ``now()`` is wall time since the link opened times ``time_scale`` (1 for a real
vehicle; K for a SITL running K times faster), so ages are in vehicle seconds. With
``lockstep`` (a ``landing sitl --lockstep`` that waits for every set-point) it is the SITL's
emulated clock itself (the latest time_boot_ms of the vehicle or the platform), so a machine
too busy to run the SITL promptly makes no state look stale and every age and extrapolation
is the same on every run; a lost link is then ``lockstep_timeout_s`` of wall-time silence. Waits for acknowledgements, parameters and
samples always end on wall time (``timeout / time_scale``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from landing import LinkError, PlatformState, Setpoints, VehicleState
from landing.deploy.safety import LinkHealth, SafeAction
from landing.frames import flu_to_frd, quat_enu_flu_to_ned_frd, rotors_to_quat
from landing.rotation import yaw_of

from ._autopilot import GUID_OPTIONS_THRUST_BIT, Autopilot, Mode, Rules, rules_for, thrust_to_unit
from ._link import Link
from ._state import StateTracker, finite

__all__ = ["MavlinkIO"]

MSG_LOCAL_POSITION_NED, MSG_ATTITUDE, MSG_ATTITUDE_TARGET, MSG_LANDING_TARGET, MSG_ODOMETRY = 32, 30, 83, 149, 331
CMD_SET_MODE, CMD_ARM, CMD_MESSAGE_INTERVAL = 176, 400, 511
ACCEPTED, IN_PROGRESS = 0, 5
_RESULTS = {0: "accepted", 1: "temporarily rejected", 2: "denied", 3: "unsupported", 4: "failed", 5: "in progress"}


class MavlinkIO:
    """One vehicle and its platform over MAVLink 2 (see the module docstring)."""

    def __init__(self, config: Any, *, connect: str, max_thrust_n: float, hover_thrust_n: float,
                 platform_top_m: float) -> None:
        self.cfg, self.url = config, connect
        self.max_thrust_n, self.hover_thrust_n, self.platform_top_m = max_thrust_n, hover_thrust_n, platform_top_m
        self.time_scale = float(config.time_scale)
        self.vehicle_id = (config.vehicle_sysid, config.vehicle_compid)
        self.platform_id = (config.platform_sysid, config.platform_compid)
        self.link: Link | None = None
        self.platform_link: Link | None = None
        self.rules: Rules | None = None
        self._t0 = time.monotonic()
        self.state = StateTracker(platform_source=config.platform_source.value, platform_top_m=platform_top_m,
                                  use_odometry=bool(config.use_odometry))
        self._rx = self.state.rx  # last receipt (vehicle clock) per kind: heartbeat, link, states
        self.mode, self.mode_name, self.armed = Mode.OTHER, "unknown", False
        self._in_control = False
        self._control_since = math.inf
        self._acks: dict[tuple[int, int], int] = {}
        self._ack_seq: dict[tuple[int, int], int] = {}
        self._seq = 0
        self.params: dict[str, float] = {}
        self.texts: list[str] = []
        self.other_heartbeats: set[tuple[int, int]] = set()
        self.seen_autopilot: str | None = None
        self._streaming = False
        self._sp: tuple[list[float], float, float] | None = None  # q (NED/FRD), thrust 0..1, yaw rate FRD
        self._last_sp_sent = self._last_hb_sent = -math.inf
        self._clock = 0.0
        self._vstamp: tuple[float, float] | None = None  # (latest vehicle stamp s, wall time it came)
        self._wall_rx = time.monotonic()  # wall time of the last message from the vehicle
        self._answered = -math.inf  # stamp of the last sample a set-point was sent for
        self._auto_answer = True  # lockstep: answer every sample with the current set-point (start, finish)

    # ------------------------------------------------------------------ plumbing
    def now(self) -> float:
        wall = time.monotonic()
        if self.cfg.lockstep and self._vstamp is not None:
            t = self._vstamp[0]  # the emulated clock itself: receipt gaps are the SITL's ticks, never wall time
        else:
            t = (wall - self._t0) * self.time_scale
        self._clock = max(self._clock, t)  # monotonic, whichever clock drives it
        return self._clock

    def _deadline(self, timeout_s: float) -> float:
        """The wall time (time.monotonic) at which a wait of ``timeout_s`` vehicle seconds ends."""
        return time.monotonic() + timeout_s / self.time_scale

    def open(self) -> None:
        """Open the link(s) without talking to anyone yet (tests fuzz this state)."""
        if self.link is not None:
            return
        from ._link import parse_key

        key = parse_key(self.cfg.signing_key_hex)
        self.link = Link(self.url, sysid=self.cfg.source_sysid, compid=self.cfg.source_compid, key=key)
        if self.cfg.platform_connect:
            self.platform_link = Link(self.cfg.platform_connect, sysid=self.cfg.source_sysid,
                                      compid=self.cfg.source_compid, key=key)

    def _links(self) -> list[Link]:
        return [lk for lk in (self.link, self.platform_link) if lk is not None]

    def _serve(self, wait_s: float) -> None:
        """Send what is due (GCS heartbeat, set-point stream), then take in all waiting messages."""
        now = self.now()
        if now - self._last_hb_sent >= 1.0:
            self._last_hb_sent = now
            for lk in self._links():
                lk.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, ACTIVE
        if self._streaming and self._sp is not None:
            if self.cfg.lockstep:  # one set-point per sample, never a resend that a waiting SITL would fly
                if self._auto_answer and self.state.stamp > self._answered:
                    self._send_setpoint()
            elif now - self._last_sp_sent >= 1.0 / self.cfg.setpoint_rate_hz:
                self._send_setpoint()
        for lk in self._links():
            for msg in lk.drain():
                self._handle(msg, lk is self.platform_link)
        if wait_s > 0 and not self.state.queue:
            self.link.wait(wait_s / self.time_scale)
            for lk in self._links():
                for msg in lk.drain():
                    self._handle(msg, lk is self.platform_link)

    def _handle(self, msg: Any, from_platform_link: bool) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        now = self.now()
        self._seq += 1  # arrival order, to tell which samples came before an acknowledgement
        if kind == "COMMAND_ACK" and src in (self.vehicle_id, self.platform_id):
            if getattr(msg, "target_system", 0) in (0, self.cfg.source_sysid):
                key = (src[0], msg.command)
                if key not in self._acks:  # the first answer counts: a retry's late duplicate comes after it
                    self._ack_seq[key] = self._seq
                self._acks[key] = msg.result
        if self.cfg.lockstep and src in (self.vehicle_id, self.platform_id):
            self._lockstep_stamp(kind, msg)  # one emulated clock stamps both systems of a lockstep SITL
            now = self.now()
        if src == self.vehicle_id and not from_platform_link:
            if self.platform_link is not None and kind in ("LOCAL_POSITION_NED", "ODOMETRY"):
                # the platform's messages of this tick left the SITL before the vehicle's on the
                # other socket: take them in first, so that the sample pairs the same tick's states
                for pm in self.platform_link.drain():
                    self._handle(pm, True)
            self._rx["link"] = now
            self._wall_rx = time.monotonic()
            self._vehicle_message(kind, msg, now)
        elif src == self.platform_id:
            self.state.platform(kind, msg, now)
        else:
            if kind == "HEARTBEAT" and getattr(msg, "type", 6) != 6:
                self.other_heartbeats.add(src)
            self.state.rejected += 1

    def _lockstep_stamp(self, kind: str, msg: Any) -> None:
        stamp = msg.time_usec / 1e6 if kind == "ODOMETRY" else getattr(msg, "time_boot_ms", None)
        if kind != "ODOMETRY" and stamp is not None:
            stamp = stamp / 1000.0
        if stamp is not None and finite(stamp) and (self._vstamp is None or stamp > self._vstamp[0]):
            self._vstamp = (float(stamp), time.monotonic())

    def _vehicle_message(self, kind: str, m: Any, now: float) -> None:
        if kind == "HEARTBEAT":
            rules = self.rules or rules_for(m.autopilot)
            if rules is None:
                self.state.rejected += 1
                return
            self.seen_autopilot = rules.autopilot.value
            if self.rules is None and self.cfg.autopilot.value in ("auto", rules.autopilot.value):
                self.rules = rules
            if self.rules is not rules:
                self.state.rejected += 1
                return
            self.mode, self.mode_name = rules.decode(m.custom_mode)
            self.armed = bool(m.base_mode & 128)
            self._rx["heartbeat"] = now
            if self._in_control and now > self._control_since and (self.mode is not Mode.EXTERNAL or not self.armed):
                self._in_control = False  # a pilot or the autopilot's failsafe took over
        elif kind == "PARAM_VALUE":
            if finite(m.param_value):
                self.params[str(m.param_id)] = float(m.param_value)
        elif kind == "STATUSTEXT":
            self.texts = (self.texts + [str(m.text)])[-5:]
        else:
            self.state.vehicle(kind, m, now, self._seq)

    # ------------------------------------------------------------------ commands and params
    def _command(self, target: tuple[int, int], command: int, *params: float, attempts: int | None = None) -> int | None:
        """COMMAND_LONG with retries until its COMMAND_ACK; the result, or None without an answer."""
        p = list(params) + [0.0] * (7 - len(params))
        key = (target[0], command)
        link = self.platform_link if target == self.platform_id and self.platform_link is not None else self.link
        for attempt in range(attempts or self.cfg.command_retries):
            self._acks.pop(key, None)
            link.mav.command_long_send(target[0], target[1], command, attempt, *p)
            deadline = self._deadline(self.cfg.ack_timeout_s)
            while time.monotonic() < deadline:
                self._serve(0.02)
                if self._acks.get(key) == IN_PROGRESS:  # the final answer follows: wait for it afresh
                    self._acks.pop(key)
                    deadline = self._deadline(self.cfg.ack_timeout_s)
                elif key in self._acks:
                    return self._acks[key]
        return None

    def _param(self, name: str) -> float | None:
        for _ in range(self.cfg.command_retries):
            self.params.pop(name, None)
            self.link.mav.param_request_read_send(*self.vehicle_id, name.encode(), -1)
            deadline = self._deadline(self.cfg.ack_timeout_s)
            while time.monotonic() < deadline:
                self._serve(0.02)
                if name in self.params:
                    return self.params[name]
        return None

    def _set_param(self, name: str, value: float) -> bool:
        for _ in range(self.cfg.command_retries):
            self.params.pop(name, None)
            self.link.mav.param_set_send(*self.vehicle_id, name.encode(), float(value), 6)  # MAV_PARAM_TYPE_INT32
            deadline = self._deadline(self.cfg.ack_timeout_s)
            while time.monotonic() < deadline:
                self._serve(0.02)
                if name in self.params:
                    return self.params[name] == float(value)
        return False

    def _wait(self, what: Any, ok: Any, timeout_s: float) -> None:
        """Serve the link until ``ok()``; LinkError(``what`` or ``what()``, built at the timeout) if not."""
        deadline = self._deadline(timeout_s)
        while not ok():
            if time.monotonic() > deadline:
                raise LinkError(what() if callable(what) else what)
            self._serve(0.02)

    # ------------------------------------------------------------------ DeployIO
    def start(self) -> None:
        """Heartbeat, autopilot rules, streams, states, armed, pre-stream, external-control mode."""
        self.open()
        cfg = self.cfg
        self._wait(self._no_heartbeat_hint, lambda: "heartbeat" in self._rx and self.rules is not None,
                   cfg.heartbeat_timeout_s)
        rules = self.rules
        if rules.autopilot is Autopilot.ARDUPILOT:
            self._check_guid_options()
        self._request_streams()
        self._wait(f"no vehicle state (LOCAL_POSITION_NED and ATTITUDE) from system {self.vehicle_id[0]} within "
                   f"{cfg.state_timeout_s:g} s; the autopilot needs a local position estimate (GPS, mocap or "
                   f"vision) and must stream these messages (PX4: `mavlink stream`, ArduPilot: SRn_POSITION, "
                   f"SRn_EXTRA1)", lambda: "position" in self._rx and "attitude" in self._rx, cfg.state_timeout_s)
        self._wait(f"no platform state ({'LANDING_TARGET' if cfg.platform_source.value == 'landing_target' else 'LOCAL_POSITION_NED'}"
                   f" from system {self.platform_id[0]} component {self.platform_id[1]}) within {cfg.state_timeout_s:g}"
                   f" s; check platform_sysid / platform_source and that the platform streams its position"
                   + ("" if self.platform_link is not None else
                      " (on its own link, as `landing sitl` serves it on its --listen port + 1: --platform-connect"
                      " udpout:HOST:PORT+1, or platform_connect in [io.mavlink])"),
                   lambda: "platform" in self._rx, cfg.state_timeout_s)
        if not self.armed:
            raise LinkError(f"the vehicle is disarmed (mode {self.mode_name}); take off, hold at the start point, "
                            f"then run deploy (it never arms or takes off by itself)")
        # set-points must already stream when the switch is requested (PX4: > 2 Hz for > 1 s);
        # meanwhile check that the requested state rates arrive (a lost request is asked again)
        self.write(Setpoints(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                             thrust_n=np.full(1, self.hover_thrust_n), yaw_rate_rad_s=np.zeros(1)))
        for attempt in range(3):
            counts, t_begin = dict(self.state.counts), self.now()
            end = t_begin + max(cfg.prestream_s, rules.prestream_s + 0.2)
            while self.now() < end:
                self._serve(0.02)
            rates = {k: (self.state.counts[k] - counts[k]) / (self.now() - t_begin) for k in counts}
            if min(rates.values()) >= 0.5 * cfg.state_rate_hz:
                break
            self._request_streams()
        slow = {k: r for k, r in rates.items() if r < cfg.min_state_rate_hz}
        if slow:
            raise LinkError(f"state streams too slow for the loop: {', '.join(f'{k} {r:.0f} Hz' for k, r in slow.items())}"
                            f" (need >= {cfg.min_state_rate_hz:g} Hz, asked {cfg.state_rate_hz:g} Hz); raise the "
                            f"telemetry rate (PX4: mavlink stream -r, ArduPilot: SRn_POSITION) or the link's baud rate")
        self._control_since = self.now()
        give_up = self._deadline(cfg.state_timeout_s)
        mode_key = (self.vehicle_id[0], CMD_SET_MODE)
        while True:  # a refusal may be temporary (a stream gap restarted PX4's one-second count)
            # lockstep: no answer may follow the request, or one already on its way when the SITL
            # switches could pass for the answer to the first sample in the new mode (loopback UDP
            # keeps the order, so every answer sent before the request arrives before the switch)
            self._auto_answer = False
            result = self._command(self.vehicle_id, CMD_SET_MODE, *rules.set_mode_params(Mode.EXTERNAL), attempts=2)
            if result == ACCEPTED or time.monotonic() > give_up:
                break
            self._auto_answer = True
            end = self._deadline(0.3)
            while time.monotonic() < end and result != ACCEPTED:
                self._serve(0.02)
                result = self._acks.get(mode_key)  # a late acceptance (a loaded link) is the answer
            if result == ACCEPTED:
                break
        if result != ACCEPTED:
            self._streaming = False
            said = f"; the autopilot said: {self.texts[-1]}" if self.texts else ""
            raise LinkError(f"the autopilot did not enter {rules.name(rules.custom_mode(Mode.EXTERNAL))} "
                            f"({_RESULTS.get(result, 'no answer')}){said}; check that the mode is enabled and "
                            f"that nothing (RC, geofence, estimator) blocks it")
        self._in_control = True  # from here on the loop answers every sample itself (write)
        self.mode, self.mode_name = Mode.EXTERNAL, rules.name(rules.custom_mode(Mode.EXTERNAL))  # the ACK says so
        self.state.drop_before(self._ack_seq[mode_key])  # start on the new mode's samples
        self._wait("no vehicle state after the mode switch", lambda: bool(self.state.queue), cfg.state_timeout_s)

    def _no_heartbeat_hint(self) -> str:
        hint = (f"no heartbeat from system {self.vehicle_id[0]} component {self.vehicle_id[1]} on {self.url} within "
                f"{self.cfg.heartbeat_timeout_s:g} s; check the connection string (udpin: listens, udpout: sends "
                f"first, tcp:, or /dev/ttyUSB0,921600), that the autopilot streams MAVLink there (PX4: mavlink "
                f"start / MAV_n_CONFIG, ArduPilot: SERIALn_PROTOCOL = 2) and the baud rate")
        if self.seen_autopilot and self.rules is None:
            hint += (f"; the vehicle runs {self.seen_autopilot}, not {self.cfg.autopilot.value}: set autopilot = "
                     f"\"{self.seen_autopilot}\" or \"auto\"")
        if self.other_heartbeats:
            hint += f"; heard heartbeats from (system, component) {sorted(self.other_heartbeats)}: set vehicle_sysid"
        bad = sum(lk.bad_signatures for lk in self._links())
        if bad:
            hint += f"; {bad} frames failed the signature check: the signing keys differ"
        elif self.link is not None and self.link.rx_errors:
            hint += f"; {self.link.rx_errors} undecodable frames (unsigned frames are dropped when signing is on)"
        return hint

    def _check_guid_options(self) -> None:
        value = self._param("GUID_OPTIONS")
        if value is None:
            raise LinkError("ArduPilot did not answer the GUID_OPTIONS parameter request; check the link")
        if int(value) & GUID_OPTIONS_THRUST_BIT:
            return
        fixed = int(value) | GUID_OPTIONS_THRUST_BIT
        if not self.cfg.set_guid_options:
            raise LinkError(f"ArduPilot reads SET_ATTITUDE_TARGET.thrust as a climb rate unless GUID_OPTIONS bit 3 "
                            f"is set (now {int(value)}); set GUID_OPTIONS = {fixed} on the vehicle, or let deploy "
                            f"set it with set_guid_options = true (--set-guid-options)")
        if not self._set_param("GUID_OPTIONS", fixed):
            raise LinkError(f"ArduPilot did not accept GUID_OPTIONS = {fixed}; set it by hand")

    def _request_streams(self) -> None:
        interval_us = 1e6 / self.cfg.state_rate_hz
        # an unanswered request is not fatal: some links stream by configuration only, and the
        # rate check before engaging names what is missing
        if self.cfg.use_odometry is None and not self.state.use_odometry:  # ODOMETRY if the vehicle streams it
            self.state.use_odometry = self._command(self.vehicle_id, CMD_MESSAGE_INTERVAL, float(MSG_ODOMETRY),
                                                    interval_us, attempts=2) == ACCEPTED
            end = self.now() + 1.0
            while self.state.use_odometry and "odometry" not in self._rx and self.now() < end:
                self._serve(0.02)  # accepted is not streamed: some autopilots only ever receive ODOMETRY
            self.state.use_odometry = "odometry" in self._rx
        vehicle = [MSG_ODOMETRY] if self.state.use_odometry else [MSG_LOCAL_POSITION_NED, MSG_ATTITUDE]
        for msg_id in vehicle:
            self._command(self.vehicle_id, CMD_MESSAGE_INTERVAL, float(msg_id), interval_us)
        self._command(self.vehicle_id, CMD_MESSAGE_INTERVAL, float(MSG_ATTITUDE_TARGET), 1e5)
        platform = MSG_LANDING_TARGET if self.cfg.platform_source.value == "landing_target" else MSG_LOCAL_POSITION_NED
        self._command(self.platform_id, CMD_MESSAGE_INTERVAL, float(platform), interval_us)

    def poll(self, timeout_s: float) -> bool:
        deadline = self._deadline(timeout_s)
        while True:
            self._serve(0.0)
            if self.state.queue:
                return True
            left = (deadline - time.monotonic()) * self.time_scale
            if left <= 0:
                return False
            self._serve(min(left, 0.01))
            if self.state.queue:
                return True

    def read(self) -> tuple[VehicleState, PlatformState, float]:
        """The oldest unread vehicle sample (ENU/FLU), the platform extrapolated to its receipt time."""
        return self.state.read()

    def write(self, setpoints: Setpoints) -> None:
        """SET_ATTITUDE_TARGET: RotorS roll/pitch at the current yaw, thrust N -> 0..1, body yaw rate."""
        yaw = float(yaw_of(self.state.q)) if self.state.q is not None else 0.0
        q_ned = quat_enu_flu_to_ned_frd(rotors_to_quat(float(setpoints.roll_rad[0]), float(setpoints.pitch_rad[0]), yaw))
        thrust = self.hover_thrust_n if setpoints.thrust_n is None else float(setpoints.thrust_n[0])
        rate = 0.0 if setpoints.yaw_rate_rad_s is None else float(setpoints.yaw_rate_rad_s[0])
        if not finite(thrust, rate, *q_ned):
            raise LinkError(f"refusing to send a non-finite set-point (thrust {thrust}, yaw rate {rate})")
        self._sp = ([float(c) for c in q_ned], thrust_to_unit(thrust, self.max_thrust_n),
                    float(flu_to_frd([0.0, 0.0, rate])[2]))
        self._streaming = True
        if not self.state.queue:  # with newer samples waiting this set-point is superseded at once
            self._send_setpoint()

    def _send_setpoint(self) -> None:
        q, thrust, yaw_rate = self._sp
        self._last_sp_sent = self.now()
        self._answered = self.state.stamp
        self.link.mav.set_attitude_target_send(int(self.now() * 1000) & 0xFFFFFFFF, *self.vehicle_id,
                                               self.rules.type_mask if self.rules else 3, q, 0.0, 0.0, yaw_rate,
                                               thrust)

    def health(self) -> LinkHealth:
        now = self.now()
        v_age = now - min(self._rx.get("position", -math.inf), self._rx.get("attitude", -math.inf))
        link_age = now - self._rx.get("link", -math.inf)
        if self.cfg.lockstep and time.monotonic() - self._wall_rx > self.cfg.lockstep_timeout_s:
            link_age = math.inf  # the vehicle clock stands still without the vehicle: judge on wall time
        return LinkHealth(vehicle_age_s=v_age, platform_age_s=now - self._rx.get("platform", -math.inf),
                          link_age_s=link_age, in_control=self._in_control,
                          mode=self.mode_name, armed=self.armed,
                          rx_errors=sum(lk.rx_errors for lk in self._links()), rejected=self.state.rejected)

    def failsafe(self, action: SafeAction) -> str:
        """Stop the stream (the autopilot's own timeout then fires too) and request hold or land."""
        self._streaming = False
        self._in_control = False
        if self.rules is None or self.link is None:
            return "no autopilot link: nothing commanded"
        mode = Mode.LAND if action is SafeAction.LAND else Mode.HOLD
        name = self.rules.name(self.rules.custom_mode(mode))
        result = self._command(self.vehicle_id, CMD_SET_MODE, *self.rules.set_mode_params(mode))
        if result == ACCEPTED:
            self.mode, self.mode_name = mode, name
        return f"requested {name}: {_RESULTS.get(result, 'no answer (the autopilot set-point timeout applies)')}"

    def finish(self) -> str:
        """Touchdown: stream zero thrust briefly, then disarm; land mode if the autopilot refuses."""
        if self._sp is not None:
            self._sp = (self._sp[0], 0.0, 0.0)
            self._auto_answer = True
            end = self.now() + 0.3
            wall_end = self._deadline(max(0.3, self.cfg.lockstep_timeout_s if self.cfg.lockstep else 0.3))
            while self.now() < end and time.monotonic() < wall_end:
                self._serve(0.02)
        self._in_control = False
        result = self._command(self.vehicle_id, CMD_ARM, 0.0)
        self._streaming = False
        if result == ACCEPTED:
            return "thrust cut and disarmed"
        return f"disarm {_RESULTS.get(result, 'unanswered')}; " + self.failsafe(SafeAction.LAND)

    def close(self) -> None:
        for lk in self._links():
            lk.close()
        self.link = self.platform_link = None
