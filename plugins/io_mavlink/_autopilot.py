"""How PX4 and ArduPilot take external attitude control: modes, type masks, thrust, timeouts.

One table per autopilot, shared by the vehicle I/O (which speaks to a real autopilot) and the
SITL (which emulates one), so both sides follow the same rules:

* PX4 (OFFBOARD): SET_ATTITUDE_TARGET is accepted as a "proof of life" only when streamed at
  > 2 Hz; the switch to OFFBOARD is refused until the stream has run for more than a second;
  losing it for COM_OF_LOSS_T (1 s) triggers the offboard-loss failsafe (COM_OBL_RC_ACT: hold
  or land). ``thrust`` is the normalised collective thrust 0..1; the body yaw rate rides along
  as feed-forward with the attitude quaternion (type mask: roll and pitch rates ignored).
* ArduPilot Copter (GUIDED_NOGPS): reads ``thrust`` as a climb-rate command (0.5 = hold
  altitude) unless GUID_OPTIONS bit 3 (value 8, "SetAttitudeTarget interprets Thrust As
  Thrust") is set; after 1 s without a new attitude target it holds level attitude and zero
  climb rate (GUIDED_ATTITUDE_TIMEOUT). Recent firmware wants all three body rates given or
  none, so we send all three (roll and pitch rate 0).

Thrust in newtons maps linearly onto 0..1 over the vehicle's maximum total thrust
(n k_f omega_max^2 = 24.0 N for the Hummingbird) on both sides. A real vehicle is not
linear in newtons: calibrate ``max_thrust_n`` = m g / hover throttle (PX4 MPC_THR_HOVER,
ArduPilot MOT_THST_HOVER) so that the hover thrust lands on the autopilot's hover throttle.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

__all__ = ["Autopilot", "Mode", "Rules", "PX4", "ARDUPILOT", "rules_for", "thrust_to_unit", "unit_to_thrust",
           "ardupilot_climb_rate_m_s", "GUID_OPTIONS_THRUST_BIT"]

MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
GUID_OPTIONS_THRUST_BIT = 8  # bit 3

# SET_ATTITUDE_TARGET type_mask bits
ROLL_RATE_IGNORE, PITCH_RATE_IGNORE, YAW_RATE_IGNORE = 1, 2, 4
THROTTLE_IGNORE, ATTITUDE_IGNORE = 64, 128


class Autopilot(enum.Enum):
    """The autopilot families the vehicle I/O and the SITL speak to."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class Mode(enum.Enum):
    """Flight modes the deploy loop cares about; everything else is OTHER (e.g. a pilot's)."""

    EXTERNAL = "external"  # PX4 OFFBOARD, ArduPilot GUIDED_NOGPS
    HOLD = "hold"  # PX4 AUTO.LOITER (Hold), ArduPilot LOITER
    LAND = "land"  # PX4 AUTO.LAND, ArduPilot LAND
    OTHER = "other"


_PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
_PX4_AUTO = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}
_APM_COPTER = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
               16: "POSHOLD", 20: "GUIDED_NOGPS"}


@dataclass(frozen=True)
class Rules:
    """One autopilot's rules for external attitude control (see the module docstring).

    Attributes:
        autopilot: the family; mav_autopilot: its HEARTBEAT.autopilot id.
        modes: Mode -> custom_mode value of the HEARTBEAT (and of DO_SET_MODE).
        type_mask: SET_ATTITUDE_TARGET type_mask we send (attitude + thrust + body yaw rate).
        prestream_s: set-points must stream this long (> 2 Hz) before the switch is accepted.
        setpoint_timeout_s: the autopilot's own reaction time to a lost set-point stream.
        params: the parameters the SITL emulates, with their defaults.
    """

    autopilot: Autopilot
    mav_autopilot: int
    modes: dict[Mode, int]
    type_mask: int
    prestream_s: float
    setpoint_timeout_s: float
    params: dict[str, float] = field(default_factory=dict)

    def custom_mode(self, mode: Mode) -> int:
        return self.modes[mode]

    def decode(self, custom_mode: int) -> tuple[Mode, str]:
        """HEARTBEAT.custom_mode -> (Mode, the autopilot's own name of it)."""
        for mode, value in self.modes.items():
            if value == custom_mode:
                return mode, self.name(custom_mode)
        return Mode.OTHER, self.name(custom_mode)

    def name(self, custom_mode: int) -> str:
        if self.autopilot is Autopilot.PX4:
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            base = _PX4_MAIN.get(main, f"MODE{main}")
            return f"{base}.{_PX4_AUTO.get(sub, sub)}" if main == 4 else base
        return _APM_COPTER.get(custom_mode, f"MODE{custom_mode}")

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE param1..3 asking for ``mode``."""
        value = self.modes[mode]
        if self.autopilot is Autopilot.PX4:
            return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float((value >> 16) & 0xFF), float((value >> 24) & 0xFF)
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(value), 0.0

    def mode_from_command(self, param2: float, param3: float) -> int:
        """The custom_mode a DO_SET_MODE asks for."""
        if self.autopilot is Autopilot.PX4:
            return (int(param2) & 0xFF) << 16 | (int(param3) & 0xFF) << 24
        return int(param2)


def _px4(main: int, sub: int = 0) -> int:
    return main << 16 | sub << 24


PX4 = Rules(Autopilot.PX4, MAV_AUTOPILOT_PX4,
            {Mode.EXTERNAL: _px4(6), Mode.HOLD: _px4(4, 3), Mode.LAND: _px4(4, 6), Mode.OTHER: _px4(3)},
            type_mask=ROLL_RATE_IGNORE | PITCH_RATE_IGNORE, prestream_s=1.0, setpoint_timeout_s=1.0,
            params={"COM_OF_LOSS_T": 1.0, "MPC_LAND_SPEED": 0.7, "MPC_THR_HOVER": 0.2924, "COM_DISARM_LAND": 2.0})
ARDUPILOT = Rules(Autopilot.ARDUPILOT, MAV_AUTOPILOT_ARDUPILOTMEGA,
                  {Mode.EXTERNAL: 20, Mode.HOLD: 5, Mode.LAND: 9, Mode.OTHER: 2},
                  type_mask=0, prestream_s=0.0, setpoint_timeout_s=1.0,
                  params={"GUID_OPTIONS": 0.0, "MOT_THST_HOVER": 0.2924, "WPNAV_SPEED_UP": 250.0,
                          "WPNAV_SPEED_DN": 150.0, "LAND_SPEED": 50.0})


def rules_for(autopilot: Autopilot | int) -> Rules | None:
    """Rules by family or by HEARTBEAT.autopilot id (None: not a supported autopilot)."""
    for rules in (PX4, ARDUPILOT):
        if autopilot in (rules.autopilot, rules.mav_autopilot):
            return rules
    return None


def thrust_to_unit(thrust_n: float, max_thrust_n: float) -> float:
    """Newtons -> SET_ATTITUDE_TARGET.thrust in 0..1 (linear over the maximum total thrust)."""
    return min(max(float(thrust_n) / max_thrust_n, 0.0), 1.0)


def unit_to_thrust(unit: float, max_thrust_n: float) -> float:
    """SET_ATTITUDE_TARGET.thrust (0..1) -> newtons: the inverse of thrust_to_unit."""
    return min(max(float(unit), 0.0), 1.0) * max_thrust_n


def ardupilot_climb_rate_m_s(unit: float, speed_up_cm_s: float, speed_down_cm_s: float) -> float:
    """ArduPilot's reading of ``thrust`` without GUID_OPTIONS bit 3: 0.5 holds, 1 climbs at
    WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN."""
    u = min(max(float(unit), 0.0), 1.0) - 0.5
    return 2.0 * u * (speed_up_cm_s if u > 0 else speed_down_cm_s) / 100.0
