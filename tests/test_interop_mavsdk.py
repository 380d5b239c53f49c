"""MAVSDK (the native binding, ``pip install mavsdk`` 4.x) against ``landing sitl``, both autopilots.

A real offboard library, driven as a user would: connect and pick the vehicle, read the
telemetry, fetch the parameter list, read and set parameters, arm/disarm rules, an attitude
offboard hold and climb, land. The SITL runs in a subprocess in real time (MAVSDK's own
timeouts are wall-clock) on loopback UDP. Tolerances are set by the physics over the waits
(seconds), not by scheduling: a stalled SITL only runs less emulated time.
"""

from __future__ import annotations

import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK is part of the test extra: pip install -e '.[test]'")
pytest.importorskip("mujoco", reason="the SITL flies the MuJoCo simulator")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action, ActionError  # noqa: E402
from mavsdk.plugins.offboard import Attitude, Offboard  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

from landing.plugins.io_mavlink._autopilot import ARDUPILOT, PX4  # noqa: E402
from landing.testing import SitlProcess, wait_for  # noqa: E402
from landing.testing import free_udp_port as free_port  # noqa: E402

START = (2.5, -2.0, 2.0)  # ENU (east 2.5 m, north -2 m, 2 m up): beside the static platform, lands on the ground


class Sitl(SitlProcess):
    """``landing sitl`` on a free loopback port (static platform, real time)."""

    def __init__(self, autopilot: str) -> None:
        self.port = free_port()
        super().__init__("--autopilot", autopilot, "--listen", f"udpin:127.0.0.1:{self.port}", "--platform-listen",
                         f"udpin:127.0.0.1:{free_port()}", "--platform", "static", "--start", ",".join(map(str, START)))


def relative_altitude(t: Telemetry) -> float:
    return t.position().relative_altitude_m


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_connects_reads_telemetry_and_params_and_flies(autopilot, tmp_path):
    rules = PX4 if autopilot == "px4" else ARDUPILOT
    sitl = Sitl(autopilot)
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert drone.add_any_connection(f"udpout://127.0.0.1:{sitl.port}").name == "SUCCESS"
        system = drone.first_autopilot(15.0)
        # the vehicle, not the platform (system 2 is a companion computer with MAV_AUTOPILOT_INVALID)
        assert system is not None and system.get_system_id() == 1 and system.has_autopilot()
        assert system.autopilot_type().name == ("PX4" if autopilot == "px4" else "ARDUPILOT")
        assert not any(s.get_system_id() == 2 and s.has_autopilot() for s in drone.get_systems())

        t = Telemetry(system)
        pos = wait_for("a position", lambda: (lambda p: p if math.isfinite(p.latitude_deg) else None)(t.position()))
        assert pos.relative_altitude_m == pytest.approx(START[2], abs=0.05)
        # each telemetry value is the last message of its kind: wait for LOCAL_POSITION_NED too
        pv = wait_for("a local position", lambda: (lambda v: v if math.isfinite(v.north_m) else None)(
            t.position_velocity_ned().position))
        assert (pv.north_m, pv.east_m, pv.down_m) == pytest.approx((START[1], START[0], -START[2]), abs=0.02)
        q = wait_for("an attitude quaternion", lambda: (lambda a: a if math.isfinite(a.w) else None)(
            t.attitude_quaternion()))
        # level, facing east (ENU yaw 0 is NED yaw 90 deg): q = (cos 45, 0, 0, sin 45)
        assert (q.w, q.x, q.y, q.z) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), abs=1e-3)
        assert wait_for("armed", t.armed) and wait_for("in the air", t.in_air)
        assert wait_for("the landed state", lambda: t.landed_state() == LandedState.IN_AIR)
        assert t.flight_mode() == FlightMode.HOLD  # PX4 AUTO.LOITER / ArduPilot LOITER
        home = wait_for("a home position", lambda: (lambda h: h if math.isfinite(h.latitude_deg) else None)(t.home()))
        assert home.latitude_deg == pytest.approx(47.397742) and home.relative_altitude_m == pytest.approx(0.0)

        # the parameter protocol: the full list, reads, a set echoed with the new value
        p = Param(system)
        params = p.get_all_params()
        names = {x.name for x in params.int_params} | {x.name for x in params.float_params}
        assert names == set(rules.params)
        if autopilot == "px4":
            assert p.get_param_int("COM_OBL_RC_ACT") == 5  # an int32 sent bytewise, as PX4 does
            assert p.get_param_float("MPC_LAND_SPEED") == pytest.approx(0.7)
            p.set_param_float("MPC_LAND_SPEED", 1.0)  # land a little faster: shorter test
            assert p.get_param_float("MPC_LAND_SPEED") == pytest.approx(1.0)
        else:
            assert p.get_param_int("LAND_SPEED") == 50  # an int16 cast to float, as ArduPilot does
            p.set_param_int("LAND_SPEED", 100)
            assert p.get_param_int("LAND_SPEED") == 100
            assert p.get_param_float("GUID_TIMEOUT") == pytest.approx(3.0)

        # arming rules in the air: PX4 refuses both arm ("Already armed") and disarm; ArduPilot
        # accepts the arm (already armed) and fails the disarm
        a = Action(system)
        if autopilot == "px4":
            with pytest.raises(ActionError, match="COMMAND_DENIED"):
                a.arm()
        with pytest.raises(ActionError, match="COMMAND_DENIED" if autopilot == "px4" else "FAILED"):
            a.disarm()
        assert t.armed()

        # attitude offboard: PX4 OFFBOARD at the hover throttle (MPC_THR_HOVER); ArduPilot GUIDED
        # (MAVSDK's offboard mode there), where thrust 0.5 is a zero climb rate (GUID_OPTIONS 0)
        hover, step = (PX4.params["MPC_THR_HOVER"].value, 0.40) if autopilot == "px4" else (0.5, 0.7)
        o = Offboard(system)
        o.set_attitude(Attitude(0.0, 0.0, 90.0, hover))  # yaw 90 deg NED: the current heading
        o.start()
        wait_for("offboard", lambda: t.flight_mode() == FlightMode.OFFBOARD)
        assert sitl.said("mode OFFBOARD" if autopilot == "px4" else "mode GUIDED")
        z0 = relative_altitude(t)
        time.sleep(2.0)
        assert relative_altitude(t) == pytest.approx(z0, abs=0.15)  # holds at the hover thrust
        o.set_attitude(Attitude(0.0, 0.0, 90.0, step))
        time.sleep(1.5)
        assert relative_altitude(t) > z0 + 0.3  # climbs on the thrust step
        o.set_attitude(Attitude(0.0, 0.0, 90.0, hover))

        # land: LAND mode, touchdown, the autopilot disarms by itself
        a.land()
        wait_for("landing", lambda: t.flight_mode() == FlightMode.LAND, 5.0)
        wait_for("on the ground", lambda: t.landed_state() == LandedState.ON_GROUND, 20.0)
        wait_for("the auto-disarm", lambda: not t.armed(), 10.0)
        assert relative_altitude(t) < 0.1

        # on the ground: arm and disarm are accepted. ArduPilot does not arm in LAND
        # (ModeLand::allows_arming): MAVSDK knows and switches to its Hold (BRAKE) before arming
        a.arm()
        wait_for("armed on the ground", t.armed, 5.0)
        if autopilot == "ardupilot":
            assert sitl.said("mode BRAKE") and t.flight_mode() == FlightMode.HOLD
        a.disarm()
        wait_for("disarmed on the ground", lambda: not t.armed(), 5.0)

        # take-off: MAVSDK's takeoff() (PX4: NAV_TAKEOFF into AUTO.TAKEOFF; ArduPilot: GUIDED, then
        # NAV_TAKEOFF); both climb to the altitude, PX4 then holds in AUTO.LOITER
        a.set_takeoff_altitude(1.5)
        if autopilot == "px4":
            p.set_param_float("MIS_TAKEOFF_ALT", 1.5)  # PX4's floor for a take-off below it
        a.arm()
        wait_for("armed for the take-off", t.armed, 5.0)
        a.takeoff()
        wait_for("the take-off altitude", lambda: relative_altitude(t) > 1.35, 15.0)
        wait_for("hovering after the take-off", lambda: abs(t.velocity_ned().down_m_s) < 0.1, 10.0)
        assert relative_altitude(t) == pytest.approx(1.5, abs=0.2)
    finally:
        drone.destroy()
        sitl.close()
