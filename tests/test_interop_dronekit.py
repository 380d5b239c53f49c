"""DroneKit-Python (``dronekit2`` 3.0.0, the maintained fork; test extra) against ``landing sitl``.

A DroneKit script as people write it, against both autopilots: ``connect(wait_ready=True)``,
the vehicle attributes, parameters (read, write, iterate), modes, arming, ``simple_takeoff``,
attitude set-points (SET_ATTITUDE_TARGET through ``message_factory``), attribute and message
listeners, ``close``. dronekit2 imports ``collections.abc`` itself: no shim for Python 3.10+.

The SITL runs in a subprocess with ``--lockstep``: the phases DroneKit cannot pace (ground
handling, the take-off) run in real time with physical tolerances and wall-clock bounds, as the
MAVSDK and MAVProxy tests do; the attitude phase is paced by DroneKit itself, a message listener
answering every ATTITUDE sample (100 Hz) with one set-point, so its assertions are in the SITL's
emulated time (LOCAL_POSITION_NED.time_boot_ms) and do not depend on the machine's load.
"""

from __future__ import annotations

import math
import os
import struct

import pytest

os.environ.setdefault("MAVLINK20", "1")  # as the SITL speaks (dronekit2 parses v2 either way)
dronekit = pytest.importorskip("dronekit", reason="dronekit2 is part of the test extra: pip install -e '.[test]'")
pytest.importorskip("mujoco", reason="the SITL flies the MuJoCo simulator")

from landing.plugins.io_mavlink._autopilot import ARDUPILOT, PX4  # noqa: E402
from landing.testing import SitlProcess, wait_for  # noqa: E402
from landing.testing import free_udp_port as free_port  # noqa: E402

START = (2.5, -2.0, 2.0)  # ENU: beside the static platform, so that it lands on the ground
EARTH_RADIUS_M, HOME = 6378137.0, (47.397742, 8.545594, 488.0)


class Sitl(SitlProcess):
    """``landing sitl --lockstep`` on a free loopback port, the platform on its own port (the default)."""

    def __init__(self, autopilot: str) -> None:
        self.port = free_port()
        super().__init__("--autopilot", autopilot, "--listen", f"udpin:127.0.0.1:{self.port}", "--platform-listen",
                         f"udpin:127.0.0.1:{free_port()}", "--platform", "static", "--start", ",".join(map(str, START)),
                         "--speed", "2", "--lockstep", "--lockstep-timeout", "5")


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_dronekit_script_flies_the_emulated_autopilot(autopilot):
    from dronekit import VehicleMode, connect

    px4 = autopilot == "px4"
    rules = PX4 if px4 else ARDUPILOT
    sitl = Sitl(autopilot)
    v = None
    try:
        v = connect(f"udpout:127.0.0.1:{sitl.port}", wait_ready=True, timeout=60, heartbeat_timeout=30)
        systems: set[int] = set()
        texts: list[str] = []

        @v.on_message("*")
        def _every(_, name, m):
            systems.add(m.get_srcSystem())

        @v.on_message("STATUSTEXT")
        def _text(_, name, m):
            texts.append(str(m.text))

        # attributes (GPS_RAW_INT, VFR_HUD, SYS_STATUS, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE)
        wait_for("heading, speeds, battery, local frame", lambda: None not in (
            v.heading, v.groundspeed, v.airspeed, v.battery, v.location.local_frame.north))
        assert v.gps_0.fix_type == 3 and v.gps_0.satellites_visible == 10 and v.gps_0.eph == 80
        g = v.location.global_frame
        assert g.lat == pytest.approx(HOME[0] + math.degrees(START[1] / EARTH_RADIUS_M), abs=2e-7)
        assert g.alt == pytest.approx(HOME[2] + START[2], abs=0.05)
        assert v.location.global_relative_frame.alt == pytest.approx(START[2], abs=0.05)
        lf = v.location.local_frame  # from the vehicle only: the platform is not on this link
        assert (lf.north, lf.east, lf.down) == pytest.approx((START[1], START[0], -START[2]), abs=0.02)
        assert v.attitude.yaw == pytest.approx(math.pi / 2, abs=0.01) and abs(v.attitude.roll) < 0.01
        assert v.velocity == pytest.approx([0.0, 0.0, 0.0], abs=0.05)
        assert v.heading == 90 and v.groundspeed == pytest.approx(0.0, abs=0.05) and v.airspeed < 0.05
        assert v.battery.voltage == pytest.approx(16.2) and v.battery.level == 90
        assert v.armed and v.mode.name == "LOITER" and v.system_status.state == "ACTIVE"
        # DroneKit's ekf_ok / is_armable read ArduPilot's EKF_STATUS_REPORT; PX4 sends ESTIMATOR_STATUS
        assert v.ekf_ok is (not px4) and v.is_armable is (not px4)
        v.wait_ready("autopilot_version", timeout=10)
        caps = v.capabilities
        assert caps.set_attitude_target and not caps.set_attitude_target_local_ned and caps.ftp
        assert caps.command_int and caps.mission_int and caps.param_union is px4  # PX4: bytewise parameters
        assert v.version.major == rules.version[0]

        # parameters: iterate, read, write
        assert set(v.parameters.keys()) == set(rules.params)
        assert all(math.isfinite(value) for _, value in v.parameters.items())
        if px4:
            assert v.parameters["MPC_LAND_SPEED"] == pytest.approx(0.7)
            v.parameters["MPC_LAND_SPEED"] = 1.0
            assert v.parameters["MPC_LAND_SPEED"] == pytest.approx(1.0)
            # DroneKit does not decode PX4's bytewise integers: the float holds the int32's bytes
            assert struct.unpack("<i", struct.pack("<f", v.parameters["COM_OBL_RC_ACT"]))[0] == 5
        else:
            assert v.parameters["LAND_SPEED"] == 50
            v.parameters["LAND_SPEED"] = 100
            assert v.parameters["LAND_SPEED"] == 100
            # AP_Param::set_float: clamped to the INT8's range, so DroneKit's check for 300 fails
            assert v.parameters.set("DISARM_DELAY", 300, retries=1) is False
            wait_for("the clamped value", lambda: v.parameters["DISARM_DELAY"] == 127)
            v.commands.download()  # the mission: HOME as item 0, asked with MISSION_REQUEST
            v.commands.wait_ready(timeout=10)
            assert v.home_location.lat == pytest.approx(HOME[0], abs=1e-5)

        # an attribute listener, added and removed
        seen = []

        def on_attitude(_, name, value):
            seen.append(value)

        v.add_attribute_listener("attitude", on_attitude)
        wait_for("attitude updates", lambda: len(seen) >= 3)
        v.remove_attribute_listener("attitude", on_attitude)

        # land, the autopilot's disarm, then the arming rules on the ground
        v.mode = VehicleMode("LAND")
        wait_for("LAND", lambda: v.mode.name == "LAND")
        wait_for("the auto-disarm", lambda: not v.armed, 30.0)
        assert v.location.global_relative_frame.alt < 0.1
        if not px4:  # ArduPilot: LAND is not armable (ModeLand::allows_arming)
            v.armed = True
            wait_for("the refusal", lambda: "Arm: Mode not armable" in texts)
            assert not v.armed
            v.mode = VehicleMode("GUIDED")
            wait_for("GUIDED", lambda: v.mode.name == "GUIDED")
        v.armed = True
        wait_for("armed on the ground", lambda: v.armed)

        # simple_takeoff: NAV_TAKEOFF. ArduPilot climbs to param7 in GUIDED; PX4 reads param7 as
        # AMSL, so 2.5 is below home and it takes MIS_TAKEOFF_ALT (2.5 m), then holds in AUTO.LOITER
        target = 1.5 if not px4 else PX4.params["MIS_TAKEOFF_ALT"].value
        v.simple_takeoff(1.5 if not px4 else 2.5)
        if px4:
            wait_for("AUTO.TAKEOFF", lambda: v.mode.name == "TAKEOFF")
        wait_for("the take-off altitude", lambda: v.location.global_relative_frame.alt > target - 0.15, 20.0)
        if px4:
            wait_for("Hold after the take-off", lambda: v.mode.name == "LOITER", 10.0)
            assert any("Using minimum takeoff altitude" in t for t in texts)

        # attitude set-points: a message listener answers every ATTITUDE sample (100 Hz) with one
        # SET_ATTITUDE_TARGET (attitude at the current yaw, all rates ignored, thrust), which paces
        # the lockstep SITL; the altitude is read against the SITL's own clock
        v.send_mavlink(v.message_factory.command_long_encode(0, 0, 511, 0, 30, 10000, 0, 0, 0, 0, 0))
        hover, step = (PX4.params["MPC_THR_HOVER"].value, 0.40) if px4 else (0.5, 0.7)  # AP: thrust = climb rate
        ctl = {"thrust": hover, "answers": 0}
        track: list[tuple[float, float]] = []

        def answer(_, name, m):
            q = [math.cos(m.yaw / 2), 0.0, 0.0, math.sin(m.yaw / 2)]
            v.send_mavlink(v.message_factory.set_attitude_target_encode(0, 0, 0, 7, q, 0, 0, 0, ctl["thrust"]))
            ctl["answers"] += 1

        def altitude(_, name, m):
            track.append((m.time_boot_ms / 1000.0, -m.z))

        v.add_message_listener("ATTITUDE", answer)
        v.add_message_listener("LOCAL_POSITION_NED", altitude)
        wait_for("the set-point stream", lambda: ctl["answers"] > 150)  # PX4: > 1 s of set-points first
        v.mode = VehicleMode("OFFBOARD" if px4 else "GUIDED_NOGPS")
        wait_for("the external mode", lambda: v.mode.name == ("OFFBOARD" if px4 else "GUIDED_NOGPS"))
        t0, z0 = track[-1]
        wait_for("2 s of emulated hover", lambda: track[-1][0] >= t0 + 2.0, 60.0)
        assert max(abs(z - z0) for t, z in track if t >= t0) < 0.15  # holds at the hover thrust
        ctl["thrust"], (t1, z1) = step, track[-1]
        wait_for("1.5 s of emulated climb", lambda: track[-1][0] >= t1 + 1.5, 60.0)
        assert track[-1][1] > z1 + 0.3  # climbs on the thrust step
        ctl["thrust"] = hover
        v.mode = VehicleMode("LOITER")  # leave the external mode before the answers stop
        wait_for("LOITER", lambda: v.mode.name == "LOITER")
        v.remove_message_listener("ATTITUDE", answer)
        v.remove_message_listener("LOCAL_POSITION_NED", altitude)

        assert systems == {1}  # only the vehicle: the platform (system 2) streams on its own link
        v.close()
        v = None
    finally:
        if v is not None:
            v.close()
        sitl.close()
    done = next(ln for ln in sitl.lines if ln.startswith("landing sitl done"))
    assert "lockstep: 0 ticks timed out" in done, done  # DroneKit answered every sample it was sent
    assert int(done.split("landing sitl done: ")[1].split()[0]) >= 350, done  # 3.5 s flown on its answers
