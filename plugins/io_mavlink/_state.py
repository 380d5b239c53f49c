"""Vehicle and platform state from MAVLink messages (no I/O): validation, frames, samples.

A *sample* is made at every vehicle position message (LOCAL_POSITION_NED, or ODOMETRY when
used) from it, the latest attitude and the latest platform state, and queued: a loop that
falls behind for a moment still sees every sample in order; a long stall drops the oldest.
Non-finite or absurd values (|x| >= 1e6) are rejected and counted. All conversions are
:mod:`landing.frames`.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from landing import LinkError, PlatformState, VehicleState
from landing.frames import euler_zyx_to_quat, frd_to_flu, ned_to_enu, quat_ned_frd_to_enu_flu
from landing.rotation import rotate

__all__ = ["StateTracker", "finite"]

FRAME_LOCAL_NED, FRAME_BODY_FRD, FRAME_LOCAL_FRD = 1, 12, 20


def finite(*values: Any) -> bool:
    try:
        return all(math.isfinite(float(v)) and abs(float(v)) < 1e6 for v in values)
    except (TypeError, ValueError):
        return False


class StateTracker:
    """Turns accepted vehicle and platform messages into queued (vehicle, platform) samples.

    Args:
        platform_source: ``system`` (the platform's LOCAL_POSITION_NED: its ground origin) or
            ``landing_target`` (LANDING_TARGET in MAV_FRAME_LOCAL_NED: the deck centre).
        platform_top_m: deck height above the platform origin (LANDING_TARGET is shifted down).
        use_odometry: take the vehicle state from ODOMETRY instead of LOCAL_POSITION_NED + ATTITUDE
            (the vehicle I/O may change it once it knows what the vehicle streams).
    """

    def __init__(self, *, platform_source: str, platform_top_m: float, use_odometry: bool) -> None:
        self.platform_source, self.platform_top_m, self.use_odometry = platform_source, platform_top_m, use_odometry
        self.rx: dict[str, float] = {}  # last receipt (vehicle clock) per kind
        self.counts = {"position": 0, "platform": 0}
        self.rejected = 0
        self.pos = self.vel = self.q = self.omega = None
        self.stamp = -math.inf
        self.plat_pos = self.plat_vel = None
        self._lt_prev: tuple[float, np.ndarray] | None = None
        self.queue: deque[tuple[Any, ...]] = deque(maxlen=8)

    # ------------------------------------------------------------------ vehicle
    def vehicle(self, kind: str, m: Any, now: float, seq: int) -> None:
        if kind == "LOCAL_POSITION_NED" and not self.use_odometry:
            if not finite(m.x, m.y, m.z, m.vx, m.vy, m.vz):
                self.rejected += 1
                return
            self.pos, self.vel = ned_to_enu([m.x, m.y, m.z]), ned_to_enu([m.vx, m.vy, m.vz])
            self._sample(m.time_boot_ms / 1000.0, now, seq)
        elif kind == "ATTITUDE" and not self.use_odometry:
            if not finite(m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed):
                self.rejected += 1
                return
            self.q = quat_ned_frd_to_enu_flu(euler_zyx_to_quat(m.roll, m.pitch, m.yaw))
            self.omega = frd_to_flu([m.rollspeed, m.pitchspeed, m.yawspeed])
            self.rx["attitude"] = now
        elif kind == "ODOMETRY" and self.use_odometry:
            self._odometry(m, now, seq)

    def _odometry(self, m: Any, now: float, seq: int) -> None:
        q = np.asarray(m.q, dtype=float)
        if (m.frame_id not in (FRAME_LOCAL_NED, FRAME_LOCAL_FRD) or not finite(m.x, m.y, m.z, m.vx, m.vy, m.vz, *q)
                or not 0.5 < float(np.linalg.norm(q)) < 1.5):
            self.rejected += 1
            return
        q_enu = quat_ned_frd_to_enu_flu(q / np.linalg.norm(q))
        vel = np.array([m.vx, m.vy, m.vz], dtype=float)
        # PX4 sends the twist in the body frame (child_frame_id BODY_FRD); others in the local frame
        vel_enu = rotate(q_enu, frd_to_flu(vel)) if m.child_frame_id == FRAME_BODY_FRD else ned_to_enu(vel)
        self.pos, self.vel, self.q = ned_to_enu([m.x, m.y, m.z]), vel_enu, q_enu
        self.omega = frd_to_flu([m.rollspeed, m.pitchspeed, m.yawspeed])
        self.rx["attitude"] = self.rx["odometry"] = now
        self._sample(m.time_usec / 1e6, now, seq)

    def _sample(self, stamp: float, now: float, seq: int) -> None:
        self.rx["position"] = now
        self.counts["position"] += 1
        if self.q is not None and self.plat_pos is not None and stamp > self.stamp:
            self.stamp = stamp
            self.queue.append((stamp, now, self.pos, self.vel, self.q, self.omega, self.plat_pos, self.plat_vel,
                               self.rx.get("platform", -math.inf), seq))

    # ------------------------------------------------------------------ platform
    def platform(self, kind: str, m: Any, now: float) -> None:
        if kind == "LOCAL_POSITION_NED" and self.platform_source == "system":
            if not finite(m.x, m.y, m.z, m.vx, m.vy, m.vz):
                self.rejected += 1
                return
            self.plat_pos, self.plat_vel = ned_to_enu([m.x, m.y, m.z]), ned_to_enu([m.vx, m.vy, m.vz])
        elif kind == "LANDING_TARGET" and self.platform_source == "landing_target":
            if m.frame != FRAME_LOCAL_NED or m.position_valid != 1 or not finite(m.x, m.y, m.z):
                self.rejected += 1
                return
            # LANDING_TARGET locates the deck; the project's platform origin is on the ground below it
            pos = ned_to_enu([m.x, m.y, m.z]) - np.array([0.0, 0.0, self.platform_top_m])
            t = m.time_usec / 1e6 if m.time_usec else now
            if self._lt_prev is not None and t > self._lt_prev[0]:
                raw = (pos - self._lt_prev[1]) / (t - self._lt_prev[0])
                a = min(1.0, (t - self._lt_prev[0]) / 0.05)  # 50 ms first-order filter of the difference
                self.plat_vel = raw if self.plat_vel is None else (1 - a) * self.plat_vel + a * raw
            self._lt_prev = (t, pos)
            self.plat_pos = pos
            if self.plat_vel is None:
                return  # no velocity from a single position yet
        else:
            return
        self.rx["platform"] = now
        self.counts["platform"] += 1

    # ------------------------------------------------------------------ samples
    def drop_before(self, seq: int) -> None:
        """Forget the queued samples that arrived before message number ``seq``."""
        while self.queue and self.queue[0][-1] < seq:
            self.queue.popleft()

    def read(self) -> tuple[VehicleState, PlatformState, float]:
        """The oldest unread sample (ENU/FLU), the platform extrapolated to its receipt time."""
        if not self.queue:
            if self.pos is None or self.q is None or self.plat_pos is None or not math.isfinite(self.stamp):
                raise LinkError("no complete vehicle and platform state received yet; call start() first")
            self.queue.append((self.stamp, self.rx["position"], self.pos, self.vel, self.q, self.omega,
                               self.plat_pos, self.plat_vel, self.rx.get("platform", -math.inf), 0))
        stamp, rx, pos, vel, q, omega, plat_pos, plat_vel, plat_rx, _ = self.queue.popleft()
        vs = VehicleState(pos.reshape(1, 3).copy(), np.asarray(q, float).reshape(1, 4).copy(),
                          vel.reshape(1, 3).copy(), np.asarray(omega, float).reshape(1, 3).copy())
        lag = min(max(rx - plat_rx, 0.0), 0.5)
        plat_vel = plat_vel if plat_vel is not None else np.zeros(3)
        ps = PlatformState((plat_pos + plat_vel * lag).reshape(1, 3), plat_vel.reshape(1, 3).copy(), np.zeros((1, 3)))
        return vs, ps, float(stamp)
