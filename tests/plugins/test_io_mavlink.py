"""The MAVLink plugin: autopilot rules, the emulated autopilot (stepped in-process), the vehicle
I/O against it, id filtering, signing and fuzzed input. Loopback UDP only, bounded in time."""

from __future__ import annotations

import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import landing
from landing.deploy.loop import vehicle_max_thrust_n
from landing.registry import build_registry

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported by anything in this process
pytest.importorskip("pymavlink", reason="pymavlink is not installed")

from landing.plugins.io_mavlink import MavlinkConfig, SitlConfig  # noqa: E402
from landing.plugins.io_mavlink._autopilot import (  # noqa: E402
    ARDUPILOT,
    PX4,
    Mode,
    ardupilot_climb_rate_m_s,
    thrust_to_unit,
    unit_to_thrust,
)
from landing.plugins.io_mavlink._link import Link  # noqa: E402
from landing.plugins.io_mavlink._sitl import EmulatedAutopilot  # noqa: E402

KEY = "11" * 32
OTHER_KEY = "22" * 32


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def registry():
    return build_registry()


class Bench:
    """An in-process SITL stepped tick by tick, and a ground-station client talking to it."""

    def __init__(self, registry, key_client: str | None = None, **sitl_kw) -> None:
        port = free_port()
        sitl_kw.setdefault("platform_listen", "same")  # the client hears both systems (the tests of the platform)
        sitl_kw.setdefault("start_m", (0.5, -0.5, 2.0))
        self.sitl = EmulatedAutopilot(SitlConfig(listen=f"udpin:127.0.0.1:{port}", **sitl_kw), registry,
                                      out=open(os.devnull, "w"))
        key = bytes.fromhex(key_client) if key_client else None
        self.client = Link(f"udpout:127.0.0.1:{port}", sysid=255, compid=190, key=key)
        self.mav = self.client.mav
        self.got: list = []
        self.mav.heartbeat_send(6, 8, 0, 0, 4)  # the SITL learns where we are
        self.step(1)

    def step(self, n: int = 1, send=None) -> list:
        out = []
        for _ in range(n):
            if send is not None:
                send()
                self.sitl.link.wait(0.02)  # loopback delivers at once; this only guards a slow machine
            self.sitl.receive()
            self.sitl.tick()
            out += self.client.drain()
        self.got += out
        return out

    def command(self, cmd: int, *params: float, target: int = 1, kind: str = "long") -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        comp = 191 if target == 2 else 1  # the platform is a companion computer, not an autopilot
        if kind == "long":
            self.mav.command_long_send(target, comp, cmd, 0, *p)
        else:  # COMMAND_INT: x, y are integers
            x, y = (0 if math.isnan(v) else int(v) for v in p[4:6])
            self.mav.command_int_send(target, comp, 0, cmd, 0, 0, *p[:4], x, y, p[6])
        self.sitl.link.wait(0.02)
        for m in self.step(3):
            if m.get_type() == "COMMAND_ACK" and m.command == cmd:
                return m.result
        return None

    def attitude(self, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.3, yaw_rate=0.0, target=1, mask=3):
        from landing.frames import quat_enu_flu_to_ned_frd, rotors_to_quat

        q = quat_enu_flu_to_ned_frd(rotors_to_quat(roll, pitch, yaw))
        self.mav.set_attitude_target_send(0, target, 1, mask, list(q), 0.0, 0.0, yaw_rate, thrust)

    def mode(self) -> tuple[Mode, str]:
        return self.sitl.rules.decode(self.sitl.custom_mode)

    def close(self) -> None:
        self.client.close()
        self.sitl.close()


# ------------------------------------------------------------------ rules and mappings


def test_registered_and_pymavlink_imported_lazily(registry):
    assert "mavlink" in registry.names("vehicle_io") and "sitl" in registry.commands
    code = ("import sys, landing.registry as r; r.build_registry(); import landing.plugins.io_mavlink; "
            "sys.exit('pymavlink' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0


def test_speaks_mavlink_2_even_if_pymavlink_was_imported_as_mavlink_1():
    code = ("import os; os.environ.pop('MAVLINK20', None); from pymavlink import mavutil; "
            "assert mavutil.mavlink.WIRE_PROTOCOL_VERSION == '1.0'; "
            "from landing.plugins.io_mavlink._link import mavutil as mu; "
            "assert mu().mavlink.WIRE_PROTOCOL_VERSION == '2.0'")
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    assert subprocess.run([sys.executable, "-c", code], env=env, timeout=60).returncode == 0


def test_vehicle_ios_satisfy_the_deploy_protocol(registry):
    from landing.deploy.safety import DeployIO
    from landing.plugins.io_sim import SimIOConfig
    from landing.testing import check_vehicle_io

    case = landing.get_case("simulation-rpm1.6")
    io = registry.build("vehicle_io", "mavlink", MavlinkConfig(), case=case, connect="udpout:127.0.0.1:9")
    assert isinstance(io, DeployIO)
    sim = registry.build("vehicle_io", "sim", SimIOConfig(start_m=(0.0, 0.0, 2.0)), case=case, registry=registry)
    assert isinstance(sim, DeployIO)
    check_vehicle_io(lambda: registry.build("vehicle_io", "sim", SimIOConfig(), case=case, registry=registry))
    sim.close()
    io.close()


def test_thrust_mapping_is_linear_over_max_thrust_on_both_sides():
    max_n = vehicle_max_thrust_n(landing.HUMMINGBIRD)
    assert max_n == pytest.approx(4 * 8.54858e-06 * 838.0 ** 2) and max_n == pytest.approx(24.0, abs=0.02)
    assert thrust_to_unit(max_n, max_n) == 1.0 and thrust_to_unit(-1.0, max_n) == 0.0
    hover = landing.HUMMINGBIRD.mass_kg * 9.8
    assert unit_to_thrust(thrust_to_unit(hover, max_n), max_n) == pytest.approx(hover)
    assert thrust_to_unit(hover, max_n) == pytest.approx(PX4.params["MPC_THR_HOVER"].value, abs=1e-3)
    # ArduPilot's climb-rate reading: 0.5 holds, 1 climbs at WPNAV_SPEED_UP, 0 sinks at WPNAV_SPEED_DN
    assert ardupilot_climb_rate_m_s(0.5, 250, 150) == 0.0
    assert ardupilot_climb_rate_m_s(1.0, 250, 150) == pytest.approx(2.5)
    assert ardupilot_climb_rate_m_s(0.0, 250, 150) == pytest.approx(-1.5)


@pytest.mark.parametrize("rules", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_mode_encoding_round_trips(rules):
    names = {Mode.EXTERNAL: {"px4": "OFFBOARD", "ardupilot": "GUIDED_NOGPS"}, Mode.HOLD: {"px4": "AUTO.LOITER",
             "ardupilot": "LOITER"}, Mode.LAND: {"px4": "AUTO.LAND", "ardupilot": "LAND"}}
    for mode, by in names.items():
        value = rules.custom_mode(mode)
        assert rules.decode(value) == (mode, by[rules.autopilot.value])
        _, p2, p3 = rules.set_mode_params(mode)
        assert rules.mode_from_command(p2, p3) == value
    assert PX4.custom_mode(Mode.EXTERNAL) == 6 << 16 and ARDUPILOT.custom_mode(Mode.EXTERNAL) == 20


def test_configs_validate_and_name_the_field():
    with pytest.raises(landing.ConfigError, match="state_rate_hz"):
        MavlinkConfig(state_rate_hz=-1.0)
    with pytest.raises(landing.ConfigError, match="setpoint_rate_hz"):
        MavlinkConfig(setpoint_rate_hz=2.0)
    with pytest.raises(landing.ConfigError, match="valid: auto, px4, ardupilot"):
        MavlinkConfig(autopilot="inav")
    with pytest.raises(landing.ConfigError, match="vehicle_sysid"):
        MavlinkConfig(vehicle_sysid=0)
    with pytest.raises(landing.ConfigError, match="64 hex"):
        MavlinkConfig(signing_key_hex="abc")
    with pytest.raises(landing.ConfigError, match="platform_sysid"):
        SitlConfig(platform_sysid=1)
    with pytest.raises(landing.ConfigError, match="connection string"):
        Link("udp://nowhere", sysid=255, compid=190)
    assert MavlinkConfig(autopilot="px4", platform_source="landing_target").platform_source.value == "landing_target"


# ------------------------------------------------------------------ the emulated autopilot's rules


def test_px4_refuses_offboard_without_a_recent_setpoint(registry):
    b = Bench(registry)
    try:
        # no stream: TEMPORARILY_REJECTED, as PX4's Commander answers a refused DO_SET_MODE
        assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 1
        b.step(5, send=b.attitude)
        b.step(105)  # the last set-point is now older than COM_OF_LOSS_T (1 s)
        assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 1
        b.step(3, send=b.attitude)
        assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 0
        assert b.mode()[1] == "OFFBOARD"
        beats = [m for m in b.step(110, send=b.attitude) if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
        assert beats and beats[-1].custom_mode == 6 << 16 and beats[-1].base_mode & 128
    finally:
        b.close()


@pytest.mark.parametrize("action,expected", [("hold", "AUTO.LOITER"), ("land", "AUTO.LAND")])
def test_px4_offboard_loss_fails_safe_after_com_of_loss_t(registry, action, expected):
    b = Bench(registry, failsafe=action)
    try:
        b.step(120, send=b.attitude)
        assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 0
        b.step(80)  # 0.8 s + 3 ticks of silence: still offboard
        assert b.mode()[1] == "OFFBOARD"
        b.step(25)
        assert b.mode()[1] == expected
        texts = [str(m.text) for m in b.got if m.get_type() == "STATUSTEXT"]
        assert any("failsafe" in t for t in texts)
    finally:
        b.close()


def test_setpoint_maps_quaternion_thrust_and_yaw_rate_into_the_emulation(registry):
    b = Bench(registry)
    try:
        b.step(120, send=lambda: b.attitude(roll=0.05, pitch=-0.1, thrust=0.5, yaw_rate=-0.4))
        assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 0
        b.step(3, send=lambda: b.attitude(roll=0.05, pitch=-0.1, thrust=0.5, yaw_rate=-0.4))
        tg = b.sitl.target
        assert tg["roll"] == pytest.approx(0.05, abs=1e-6) and tg["pitch"] == pytest.approx(-0.1, abs=1e-6)
        assert tg["thrust_n"] == pytest.approx(0.5 * vehicle_max_thrust_n(landing.HUMMINGBIRD), rel=1e-6)
        assert tg["yaw_rate"] == pytest.approx(0.4)  # FRD -0.4 rad/s is +0.4 rad/s about FLU z
        fc = b.sitl.veh.fc
        assert fc.thrust_cmd[0] == pytest.approx(tg["thrust_n"]) and fc.yaw_rate_cmd[0] == pytest.approx(0.4)
        assert fc.roll_ref[0] == pytest.approx(0.05, abs=1e-6) and fc.pitch_ref[0] == pytest.approx(-0.1, abs=1e-6)
        echo = [m for m in b.step(30) if m.get_type() == "ATTITUDE_TARGET"]
        assert echo and echo[-1].thrust == pytest.approx(0.5) and echo[-1].body_yaw_rate == pytest.approx(-0.4)
    finally:
        b.close()


def test_ardupilot_reads_thrust_as_climb_rate_unless_guid_options_bit_3(registry):
    b = Bench(registry, autopilot="ardupilot")
    try:
        assert b.command(176, *ARDUPILOT.set_mode_params(Mode.EXTERNAL)) == 0  # no pre-stream needed
        b.step(2, send=lambda: b.attitude(thrust=0.6, mask=0))
        assert b.sitl.target["climb_m_s"] == pytest.approx(0.5)  # (0.6 - 0.5) * 2 * 2.5 m/s
        b.mav.param_set_send(1, 1, b"GUID_OPTIONS", 8.0, 6)
        values = [m for m in b.step(3) if m.get_type() == "PARAM_VALUE"]
        assert values and str(values[-1].param_id) == "GUID_OPTIONS" and values[-1].param_value == 8.0
        b.step(2, send=lambda: b.attitude(thrust=0.6, mask=0))
        assert b.sitl.target["climb_m_s"] is None
        assert b.sitl.veh.fc.thrust_cmd[0] == pytest.approx(0.6 * vehicle_max_thrust_n(landing.HUMMINGBIRD))
        b.mav.param_set_send(1, 1, b"GUID_TIMEOUT", 1.0, 9)
        b.step(80)  # 0.8 s without a target: still flying it
        assert not b.sitl.timed_out
        b.step(25)  # > GUID_TIMEOUT (1 s here, 3 s by default) without a target: level, zero climb
        assert b.sitl.timed_out and b.mode()[1] == "GUIDED_NOGPS"
        assert b.sitl.veh.fc.roll_ref[0] == 0.0 and b.sitl.veh.fc.pitch_ref[0] == 0.0
    finally:
        b.close()


NAN = math.nan


@pytest.mark.parametrize("autopilot,in_air_arm,in_air_disarm", [("px4", 2, 2), ("ardupilot", 0, 4)])
def test_arming_commands_are_acknowledged_by_the_rules(registry, autopilot, in_air_arm, in_air_disarm):
    b = Bench(registry, autopilot=autopilot)
    try:
        # unused parameters arrive as NaN, as MAVSDK and QGroundControl send them
        assert b.command(400, 1.0, NAN, NAN, NAN, NAN, NAN, NAN) == in_air_arm  # PX4: "Already armed" in the air
        assert b.command(400, 0.0, NAN, NAN, NAN, NAN, NAN, NAN) == in_air_disarm  # PX4 DENIED, ArduPilot FAILED
        assert b.sitl.armed
        assert b.command(400, 0.0, 21196.0, NAN, NAN, NAN, NAN, NAN) == 0  # forced
        assert not b.sitl.armed
        assert b.command(400, NAN) == 3 and b.command(31337) == 3  # no arming action; unsupported command
    finally:
        b.close()


def test_set_message_interval_changes_stream_rates(registry):
    b = Bench(registry)
    try:
        def count(msgs, sysid, kind):
            return sum(1 for m in msgs if m.get_srcSystem() == sysid and m.get_type() == kind)

        assert 8 <= count(b.step(100), 1, "LOCAL_POSITION_NED") <= 12  # default 10 Hz
        assert b.command(511, 32.0, 20000.0) == 0  # 50 Hz
        assert b.command(511, 32.0, 10000.0, target=2) == 0  # the platform is its own system
        msgs = b.step(100)
        assert 48 <= count(msgs, 1, "LOCAL_POSITION_NED") <= 52 and count(msgs, 2, "LOCAL_POSITION_NED") >= 99
        assert b.command(511, 999.0, 10000.0) == 3
    finally:
        b.close()


def test_setpoints_for_other_systems_are_ignored(registry):
    b = Bench(registry)
    try:
        before = b.sitl.rejected
        b.step(5, send=lambda: b.attitude(thrust=0.9, target=7))
        assert b.sitl.target is None and b.sitl.rejected >= before + 5
    finally:
        b.close()


def test_signing_rejects_unsigned_and_wrongly_signed_setpoints(registry):
    b = Bench(registry, key_client=KEY, signing_key_hex=KEY)
    try:
        assert any(m.get_type() == "HEARTBEAT" and m.get_signed() for m in b.step(100))
        b.mav.signing.sign_outgoing = False  # an unsigned SET_ATTITUDE_TARGET
        b.step(3, send=lambda: b.attitude(thrust=0.77))
        assert b.sitl.target is None and b.sitl.link.rx_errors >= 3
        b.mav.signing.sign_outgoing = True
        intruder = Link(b.client.url, sysid=255, compid=190, key=bytes.fromhex(OTHER_KEY))
        try:
            for _ in range(3):
                intruder.mav.set_attitude_target_send(0, 1, 1, 3, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.66)
                b.step(1)
        finally:
            intruder.close()
        assert b.sitl.target is None
        b.step(3, send=lambda: b.attitude(thrust=0.55))
        assert b.sitl.target is not None and b.sitl.target["thrust"] == pytest.approx(0.55)
    finally:
        b.close()


# ------------------------------------------------------------------ fuzzing both sides


def frame(msgid: int, payload: bytes, sysid: int = 255, compid: int = 190, seq: int = 0) -> bytes:
    """A well-formed MAVLink 2 frame (valid CRC) around an arbitrary payload."""
    from pymavlink.generator.mavcrc import x25crc

    from landing.plugins.io_mavlink._link import mavutil

    extra = mavutil().mavlink.mavlink_map[msgid].crc_extra
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    crc = x25crc(header[1:] + payload + bytes([extra]))
    return header + payload + struct.pack("<H", crc.crc)


FUZZ_IDS = [0, 30, 32, 76, 82, 83, 149, 11, 20, 23, 22, 77, 253, 331]
garbage = st.binary(min_size=0, max_size=300)
framed = st.tuples(st.sampled_from(FUZZ_IDS), st.binary(min_size=0, max_size=80), st.sampled_from([1, 2, 7, 255]))


@settings(max_examples=int(os.environ.get("FUZZ_N", "150")), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(garbage, framed), min_size=1, max_size=8))
def test_fuzzed_bytes_never_crash_the_sitl(fuzz_bench, chunks):
    b = fuzz_bench
    for c in chunks:
        data = c if isinstance(c, bytes) else frame(c[0], c[1], sysid=c[2], compid=1 if c[2] < 255 else 190)
        b.client.conn.port.sendto(data, b.client.conn.destination_addr)
    b.step(2)
    assert b.sitl.t > 0 and all(math.isfinite(v) for v in b.sitl.veh.vehicle_state().position_m[0])


@pytest.fixture(scope="module")
def fuzz_bench(registry):
    b = Bench(registry)
    yield b
    # still serving after the fuzzing (well-framed fuzz from a ground-station id is a legitimate
    # command, so first put the vehicle back: armed, in hold), then a set-point round trip works
    acks = [b.command(400, 1.0, 21196.0) for _ in range(3)]  # forced: a fuzzed disarm may have left it falling
    assert 0 in acks, (acks, b.sitl.summary())
    assert b.command(176, *PX4.set_mode_params(Mode.HOLD)) == 0
    b.step(120, send=b.attitude)
    assert b.command(176, *PX4.set_mode_params(Mode.EXTERNAL)) == 0, b.sitl.__dict__.get("mode")
    b.close()


@pytest.fixture(scope="module")
def fuzzed_io(registry):
    port = free_port()
    io = registry.build("vehicle_io", "mavlink", MavlinkConfig(), case=landing.get_case("simulation-rpm1.6"),
                        connect=f"udpin:127.0.0.1:{port}")
    io.open()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield io, tx, ("127.0.0.1", port)
    tx.close()
    io.close()


@settings(max_examples=int(os.environ.get("FUZZ_N", "150")), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(garbage, framed), min_size=1, max_size=8))
def test_fuzzed_bytes_never_crash_the_vehicle_io(fuzzed_io, chunks):
    io, tx, addr = fuzzed_io
    for c in chunks:  # frames claim to come from the vehicle (1, 1) or the platform (2, 1)
        tx.sendto(c if isinstance(c, bytes) else frame(c[0], c[1], sysid=c[2], compid=1), addr)
    io.poll(0.005)
    h = io.health()
    assert h.rx_errors >= 0 and h.rejected >= 0
    try:
        vs, ps, t = io.read()
    except landing.LinkError:
        return  # nothing complete yet: a clear error, never garbage
    assert np.isfinite(vs.position_m).all() and np.isfinite(vs.quaternion_wxyz).all()
    assert np.isfinite(ps.position_m).all() and math.isfinite(t)


# ------------------------------------------------------------------ the vehicle I/O against a running SITL


class RunningSitl:
    """The SITL's real-time loop in a thread (emulated time ``speed`` x faster)."""

    def __init__(self, registry, speed: float = 4.0, **kw) -> None:
        self.port, self.platform_port = free_port(), free_port()  # the platform on its own link (the default)
        self.sitl = EmulatedAutopilot(SitlConfig(listen=f"udpin:127.0.0.1:{self.port}", speed=speed,
                                                 platform_listen=f"udpin:127.0.0.1:{self.platform_port}",
                                                 start_m=(0.5, -0.5, 2.0), **kw), registry, out=open(os.devnull, "w"))
        self.speed = speed
        self.thread = threading.Thread(target=self.sitl.run, daemon=True)
        self.thread.start()

    def io(self, registry, **kw):
        kw.setdefault("platform_connect", f"udpout:127.0.0.1:{self.platform_port}")
        cfg = MavlinkConfig(time_scale=self.speed, heartbeat_timeout_s=2.0, **kw)
        return registry.build("vehicle_io", "mavlink", cfg, case=landing.get_case("simulation-rpm1.6"),
                              connect=f"udpout:127.0.0.1:{self.port}")

    def close(self) -> None:
        self.sitl.stop()
        self.thread.join(timeout=10)


def test_no_heartbeat_is_a_link_error_with_a_fix_hint(registry):
    io = registry.build("vehicle_io", "mavlink", MavlinkConfig(heartbeat_timeout_s=0.3),
                        case=landing.get_case("simulation-rpm1.6"), connect=f"udpout:127.0.0.1:{free_port()}")
    t0 = time.monotonic()
    with pytest.raises(landing.LinkError, match="no heartbeat from system 1.*connection string"):
        io.start()
    assert time.monotonic() - t0 < 3.0
    io.close()


def test_wrong_signing_key_is_reported(registry):
    run = RunningSitl(registry, signing_key_hex=KEY)
    io = run.io(registry, signing_key_hex=OTHER_KEY)
    try:
        with pytest.raises(landing.LinkError, match="signature check: the signing keys differ"):
            io.start()
    finally:
        io.close()
        run.close()


def test_io_engages_px4_and_ignores_foreign_ids_and_unsigned_frames(registry):
    run = RunningSitl(registry, signing_key_hex=KEY)
    io = run.io(registry, signing_key_hex=KEY)
    spoof = Link(f"udpout:127.0.0.1:{run.port}", sysid=9, compid=1)  # a stranger on the same link
    try:
        io.start()
        assert io.health().in_control and io.mode_name == "OFFBOARD"
        vs, ps, _ = io.read()
        np.testing.assert_allclose(vs.position_m[0], [0.5, -0.5, 2.0], atol=0.01)
        # a spoofed vehicle state from another system, and an unsigned one claiming the vehicle's ids
        fake = Link(f"udpin:127.0.0.1:{free_port()}", sysid=1, compid=1)
        raw = fake.mav.local_position_ned_encode(0, 50.0, 50.0, -50.0, 0, 0, 0).pack(fake.mav)
        fake.close()
        before = io.health()
        for _ in range(5):
            spoof.mav.local_position_ned_send(0, 50.0, 50.0, -50.0, 0, 0, 0)
            io.link.conn.port.sendto(bytes(raw), io.link.conn.port.getsockname())
            io.poll(0.05)
        vs, _, _ = io.read()
        assert abs(vs.position_m[0, 0]) < 1.0 and io.health().rx_errors >= before.rx_errors + 5
    finally:
        spoof.close()
        io.close()
        run.close()


def test_a_mode_acceptance_later_than_the_retries_still_engages(registry):
    """A loaded link answers DO_SET_MODE after both attempts' timeouts, while the io pauses
    before asking again: the late acceptance is the answer (the autopilot is in OFFBOARD), not
    a reason to ask again and report that the autopilot did not enter the mode."""
    run = RunningSitl(registry, speed=1.0)
    io = run.io(registry, ack_timeout_s=0.1)  # two attempts: 0.2 s, then a 0.3 s pause
    handle, held, delayed = io._handle, [], []

    def late(msg, from_platform_link):  # the vehicle's acknowledgements of DO_SET_MODE arrive 0.35 s late
        if msg.get_type() == "COMMAND_ACK" and msg.command == 176:
            held.append((time.monotonic() + 0.35, msg, from_platform_link))
            delayed.append(msg)
        while held and held[0][0] <= time.monotonic():
            handle(*held.pop(0)[1:])
        if msg.get_type() != "COMMAND_ACK" or msg.command != 176:
            handle(msg, from_platform_link)

    io._handle = late
    try:
        io.start()
        assert io.health().in_control and io.mode_name == "OFFBOARD"
        assert delayed  # the acknowledgement was held back
    finally:
        io.close()
        run.close()


def test_tcp_link_engages(registry):
    port = free_port()
    with socket.socket() as probe:  # the free UDP port may be taken for TCP; ask TCP for one
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    sitl = EmulatedAutopilot(SitlConfig(listen=f"tcpin:127.0.0.1:{port}", speed=4.0, start_m=(0.5, -0.5, 2.0),
                                        platform_listen="same"),
                             registry, out=open(os.devnull, "w"))
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    io = registry.build("vehicle_io", "mavlink", MavlinkConfig(time_scale=4.0, heartbeat_timeout_s=2.0),
                        case=landing.get_case("simulation-rpm1.6"), connect=f"tcp:127.0.0.1:{port}")
    try:
        io.start()
        assert io.mode_name == "OFFBOARD" and io.poll(0.5)
        vs, _, _ = io.read()
        np.testing.assert_allclose(vs.position_m[0], [0.5, -0.5, 2.0], atol=0.01)
    finally:
        io.close()
        sitl.stop()
        thread.join(timeout=10)


def test_ardupilot_without_guid_options_bit_is_refused_then_fixed_on_request(registry):
    run = RunningSitl(registry, autopilot="ardupilot")
    try:
        io = run.io(registry)
        with pytest.raises(landing.LinkError, match="GUID_OPTIONS"):
            io.start()
        io.close()
        io = run.io(registry, set_guid_options=True)
        io.start()
        assert run.sitl.params["GUID_OPTIONS"] == 8.0 and io.mode_name == "GUIDED_NOGPS"
        io.close()
    finally:
        run.close()


@pytest.mark.parametrize("kw,io_kw", [({"platform_stream": "landing_target"}, {"platform_source": "landing_target"}),
                                      ({"odometry": True}, {"use_odometry": True}), ({"odometry": True}, {})],
                         ids=["landing_target", "odometry", "odometry-when-streamed"])
def test_platform_from_landing_target_and_state_from_odometry(registry, kw, io_kw):
    run = RunningSitl(registry, **kw)
    io = run.io(registry, **io_kw)
    try:
        io.start()
        for _ in range(60):  # fly a little so that the platform moves and the filter settles
            io.poll(0.05)
            vs, ps, _ = io.read()
            io.write(landing.Setpoints(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                                       thrust_n=np.full(1, 7.02), yaw_rate_rad_s=np.zeros(1)))
        truth_v, truth_p = run.sitl.veh.vehicle_state(), run.sitl.veh.platform_state()
        np.testing.assert_allclose(ps.position_m[0], truth_p.position_m[0], atol=0.08)  # < 2 samples of motion
        np.testing.assert_allclose(ps.velocity_m_s[0], truth_p.velocity_m_s[0], atol=0.15)
        np.testing.assert_allclose(vs.position_m[0], truth_v.position_m[0], atol=0.05)
        assert abs(float(np.dot(vs.quaternion_wxyz[0], truth_v.quaternion_wxyz[0]))) > 0.999
        assert io.state.use_odometry is bool(kw.get("odometry"))
    finally:
        io.close()
        run.close()


# ------------------------------------------------------------------ toward any ground station


def of(msgs, kind: str, sysid: int = 1) -> list:
    return [m for m in msgs if m.get_type() == kind and m.get_srcSystem() == sysid]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_identity_vehicle_first_platform_not_an_autopilot(registry, autopilot):
    b = Bench(registry, autopilot=autopilot)
    try:
        beats = [m for m in b.got + b.step(110) if m.get_type() == "HEARTBEAT"]
        first = beats[0]
        assert (first.get_srcSystem(), first.get_srcComponent()) == (1, 1)  # announced first
        assert first.type == 2 and first.autopilot == (12 if autopilot == "px4" else 3)
        plat = [m for m in beats if m.get_srcSystem() == 2]
        assert plat and all(m.get_srcComponent() == 191 and m.type == 18 and m.autopilot == 8 for m in plat)
        # a new client's heartbeat is answered by the vehicle's at once, before any tick
        other = Link(b.client.url, sysid=254, compid=190)
        try:
            other.mav.heartbeat_send(6, 8, 0, 0, 4)
            b.sitl.link.wait(0.05)
            b.sitl.receive()  # (udpin answers the latest sender: the new client)
            other.wait(0.05)
            assert [(m.get_srcSystem(), m.get_srcComponent()) for m in other.drain()] == [(1, 1)]
        finally:
            other.close()
    finally:
        b.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_autopilot_version_on_request_message_and_capabilities_request(registry, autopilot):
    rules = PX4 if autopilot == "px4" else ARDUPILOT
    b = Bench(registry, autopilot=autopilot)
    try:
        nan = math.nan
        assert b.command(512, 148.0, nan, nan, nan, nan, nan, nan) == 0
        assert b.command(520, 1.0, nan, nan, nan, nan, nan, nan, kind="int") == 0
        versions = of(b.got, "AUTOPILOT_VERSION")
        assert len(versions) == 2 and versions[0].capabilities == rules.capabilities
        # the bits by pymavlink's own enum (common.xml), not by the emulation's constants
        from landing.plugins.io_mavlink._link import mavutil

        ml = mavutil().mavlink
        want = (ml.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | ml.MAV_PROTOCOL_CAPABILITY_FTP
                | ml.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | (ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if autopilot == "px4"
                   else ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST))
        assert versions[0].capabilities == want  # nothing announced that the emulation does not do
        assert versions[0].flight_sw_version >> 24 == rules.version[0]
        assert b.command(512, 245.0) == 0 and of(b.got, "EXTENDED_SYS_STATE")
        assert b.command(512, 9999.0) == 3 and b.command(512, nan) == 3
        assert b.command(410, nan) == 0 and of(b.got, "HOME_POSITION")[-1].latitude == int(47.397742e7)
    finally:
        b.close()


def test_every_stream_takes_set_message_interval_and_stops_on_minus_one(registry):
    b = Bench(registry)
    try:
        for name, msg_id in [("SYS_STATUS", 1), ("ATTITUDE", 30), ("ATTITUDE_QUATERNION", 31),
                             ("GLOBAL_POSITION_INT", 33), ("HOME_POSITION", 242), ("EXTENDED_SYS_STATE", 245)]:
            assert b.command(511, float(msg_id), 20000.0, math.nan, math.nan, math.nan, math.nan, 0.0) == 0
            assert 45 <= len(of(b.step(100), name)) <= 52, name  # 50 Hz
            assert b.command(511, float(msg_id), -1.0) == 0
            assert of(b.step(30), name) == [], name
            assert b.command(511, float(msg_id), 0.0, kind="int") == 0  # back to the default
            b.mav.command_long_send(1, 1, 510, 0, float(msg_id), 0, 0, 0, 0, 0, 0)
            b.sitl.link.wait(0.02)
            reply = of(b.step(2), "MESSAGE_INTERVAL")
            assert reply and reply[-1].interval_us == round(b.sitl.telemetry.defaults[(1, msg_id)] * 1e6)
    finally:
        b.close()


def test_param_protocol_list_by_index_by_name_and_set_with_echo(registry):
    b = Bench(registry)
    try:
        b.mav.param_request_list_send(1, 1)
        b.sitl.link.wait(0.02)
        values = of(b.step(2), "PARAM_VALUE")
        names = [str(v.param_id) for v in values]
        assert names == list(PX4.params) and {v.param_count for v in values} == {len(PX4.params)}
        assert [v.param_index for v in values] == list(range(len(PX4.params)))
        # PX4 sends an INT32 as its bytes in the float field
        act = values[names.index("COM_OBL_RC_ACT")]
        assert act.param_type == 6 and struct.unpack("<i", struct.pack("<f", act.param_value))[0] == 5

        def read(name: bytes, index: int):
            b.mav.param_request_read_send(1, 1, name, index)
            b.sitl.link.wait(0.02)
            return of(b.step(2), "PARAM_VALUE")

        by_index = read(b"ignored", 2)
        assert len(by_index) == 1 and str(by_index[0].param_id) == names[2] and by_index[0].param_index == 2
        by_name = read(b"MPC_LAND_SPEED", -1)
        assert by_name[0].param_value == pytest.approx(0.7) and by_name[0].param_index == names.index("MPC_LAND_SPEED")
        assert read(b"NO_SUCH_PARAM", -1) == [] and read(b"", 99) == []  # no answer, as the autopilots
        b.mav.param_set_send(1, 1, b"MPC_LAND_SPEED", 1.2, 9)
        b.sitl.link.wait(0.02)
        echo = of(b.step(2), "PARAM_VALUE")
        assert echo[0].param_value == pytest.approx(1.2) and b.sitl.params["MPC_LAND_SPEED"] == pytest.approx(1.2)
        land = struct.unpack("<f", struct.pack("<i", 4))[0]  # PX4 clients send ints bytewise too
        b.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", land, 6)
        b.sitl.link.wait(0.02)
        b.step(2)
        assert b.sitl.params["COM_OBL_RC_ACT"] == 4.0
    finally:
        b.close()


def test_ardupilot_integer_params_are_clamped_and_truncated_as_ap_param_set_float(registry):
    b = Bench(registry, autopilot="ardupilot")
    try:
        def put(name: bytes, value: float, ptype: int) -> list:
            b.mav.param_set_send(1, 1, name, value, ptype)
            b.sitl.link.wait(0.02)
            return of(b.step(2), "PARAM_VALUE")

        # AP_Param::set_float: +-0.01, clamped to the stored type's range, truncated toward zero
        for value, stored in [(300.0, 127.0), (-300.0, -128.0), (2.7, 2.0), (-1.999, -2.0), (5.999, 6.0)]:
            echo = put(b"DISARM_DELAY", value, 9)  # the type in the message is ignored: the stored INT8 counts
            assert echo[0].param_value == stored and echo[0].param_type == 2, value
            assert b.sitl.params["DISARM_DELAY"] == stored
        assert put(b"LAND_SPEED", 1e9, 4)[0].param_value == 32767.0  # INT16
        assert put(b"DISARM_DELAY", math.nan, 2) == [] and b.sitl.params["DISARM_DELAY"] == 6.0  # NaN: no answer
        assert put(b"LAND_SPEED", 80.0, 4)[0].param_value == 80.0 and b.sitl._land_speed() == pytest.approx(0.8)
    finally:
        b.close()


@pytest.mark.parametrize("autopilot,count", [("px4", 0), ("ardupilot", 1)])
def test_mission_protocol_answers_an_empty_mission_and_ping_and_timesync(registry, autopilot, count):
    b = Bench(registry, autopilot=autopilot)
    try:
        b.mav.mission_request_list_send(1, 1, 0)
        b.sitl.link.wait(0.02)
        got = of(b.step(2), "MISSION_COUNT")
        assert got and got[0].count == count and got[0].target_system == 255
        if count:
            b.mav.mission_request_int_send(1, 1, 0, 0)
            b.sitl.link.wait(0.02)
            item = of(b.step(2), "MISSION_ITEM_INT")
            assert item and item[0].seq == 0 and item[0].x == int(47.397742e7)  # HOME
        b.mav.mission_count_send(1, 1, 3, 0)  # an upload: not taken
        b.sitl.link.wait(0.02)
        assert of(b.step(2), "MISSION_ACK")[0].type == 3
        b.mav.ping_send(123456, 7, 0, 0)
        b.mav.timesync_send(0, 987654321)
        b.sitl.link.wait(0.02)
        msgs = b.step(2)
        assert of(msgs, "PING")[0].seq == 7 and of(msgs, "PING")[0].target_system == 255
        assert of(msgs, "TIMESYNC")[0].ts1 == 987654321 and of(msgs, "TIMESYNC")[0].tc1 > 0
    finally:
        b.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_nav_land_over_command_int_lands_reports_landed_state_and_disarms(registry, autopilot):
    b = Bench(registry, autopilot=autopilot)
    try:
        assert b.command(511, 245.0, 100000.0) == 0  # EXTENDED_SYS_STATE at 10 Hz
        assert of(b.step(20), "EXTENDED_SYS_STATE")[-1].landed_state == 2  # in the air
        assert b.command(21, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, kind="int") == 0
        assert b.mode()[0] is Mode.LAND and of(b.step(20), "EXTENDED_SYS_STATE")[-1].landed_state == 4  # landing
        speed = 0.7 if autopilot == "px4" else 0.5
        msgs = b.step(int((2.0 / speed + 3.5) * 100))  # down from 2 m, then the autopilot's disarm delay
        assert not b.sitl.armed and of(msgs, "EXTENDED_SYS_STATE")[-1].landed_state == 1  # on the ground
        assert b.sitl.veh.vehicle_state().position_m[0, 2] < 0.1
        if autopilot == "ardupilot":  # LAND does not allow arming (mode.h ModeLand::allows_arming)
            assert b.command(400, 1.0, math.nan) == 4 and not b.sitl.armed
            assert b.command(400, 1.0, 21196.0) == 4 and not b.sitl.armed  # a mandatory check: not even forced
            assert b.command(176, 1.0, 5.0) == 0  # LOITER
        assert b.command(400, 1.0, math.nan) == 0 and b.sitl.armed  # arm on the ground
        b.step(50)
        assert b.sitl.veh.vehicle_state().position_m[0, 2] < 0.1  # idles on the ground
        assert b.command(400, 0.0, math.nan) == 0 and not b.sitl.armed
    finally:
        b.close()


def test_modes_outside_the_emulated_set_are_refused_with_the_autopilots_results(registry):
    px4, apm = Bench(registry), Bench(registry, autopilot="ardupilot")
    try:
        assert px4.command(176, 1.0, 1.0, 0.0) == 1  # MANUAL: TEMPORARILY_REJECTED
        assert px4.command(176, 1.0, 4.0, 4.0) == 1  # AUTO.MISSION
        assert px4.command(176, 0.0, 3.0, 0.0) == 2  # no custom-mode flag: DENIED
        assert px4.command(176, 1.0, 3.0, math.nan) == 0 and px4.mode()[1] == "POSCTL"  # NaN sub mode = 0
        assert apm.command(176, 1.0, 0.0) == 4  # STABILIZE: FAILED
        assert apm.command(176, 1.0, 17.0) == 0 and apm.mode() == (Mode.HOLD, "BRAKE")
        apm.mav.set_mode_send(1, 1, 4)  # SET_MODE GUIDED, acknowledged as SET_MODE (11) by ArduPilot
        apm.sitl.link.wait(0.02)
        acks = [m for m in apm.step(3) if m.get_type() == "COMMAND_ACK"]
        assert acks and acks[-1].command == 11 and acks[-1].result == 0 and apm.mode() == (Mode.EXTERNAL, "GUIDED")
    finally:
        px4.close()
        apm.close()


def test_ardupilot_guided_flies_attitude_targets_and_tracks_the_quaternion_yaw(registry):
    b = Bench(registry, autopilot="ardupilot")
    try:
        assert b.command(176, 1.0, 4.0) == 0  # GUIDED
        z0 = b.sitl.veh.vehicle_state().position_m[0, 2]
        b.step(100, send=lambda: b.attitude(thrust=0.5, mask=7, yaw=0.3))  # rates ignored: fly the yaw
        vs = b.sitl.veh.vehicle_state()
        assert abs(vs.position_m[0, 2] - z0) < 0.05  # 0.5 is a zero climb rate (GUID_OPTIONS 0)
        from landing.rotation import yaw_of

        assert float(yaw_of(vs.quaternion_wxyz)[0]) == pytest.approx(0.3, abs=0.05)
        b.step(100, send=lambda: b.attitude(thrust=0.7, mask=7, yaw=0.3))
        assert b.sitl.veh.vehicle_state().position_m[0, 2] > z0 + 0.3  # climbs at 1 m/s
    finally:
        b.close()


def test_a_retried_commands_late_duplicate_ack_does_not_move_the_first_answer(registry):
    """A slow autopilot answers a retried DO_SET_MODE twice; the samples between the two answers
    are already in the new mode and must be kept (lockstep waits for the answer to the first)."""
    from landing.plugins.io_mavlink._link import mavutil

    io = registry.build("vehicle_io", "mavlink", MavlinkConfig(), case=landing.get_case("simulation-rpm1.6"),
                        connect="udpout:127.0.0.1:9")
    ml = mavutil().mavlink
    vehicle = ml.MAVLink(None, srcSystem=1, srcComponent=1)

    def feed(msg):
        msg.pack(vehicle)
        io._handle(msg, False)

    feed(vehicle.command_ack_encode(176, 0, 0, 0, 255, 190))
    first = io._ack_seq[(1, 176)]
    feed(vehicle.local_position_ned_encode(10, 0, 0, -2, 0, 0, 0))
    feed(vehicle.command_ack_encode(176, 0, 0, 0, 255, 190))  # the retry's duplicate
    assert io._ack_seq[(1, 176)] == first and io._acks[(1, 176)] == 0
    io.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_nav_takeoff_on_the_ground_takes_off_as_the_firmware(registry, autopilot):
    b = Bench(registry, autopilot=autopilot, start_m=(0.5, -0.5, 0.3))
    try:
        nan = math.nan
        assert b.command(21, nan, nan, nan, nan, nan, nan, nan) == 0
        b.step(500)  # lands from 0.3 m and disarms
        assert not b.sitl.armed and b.sitl.on_ground
        if autopilot == "px4":
            # Commander: AUTO.TAKEOFF even disarmed; Navigator: param7 is AMSL, below home +
            # MIS_TAKEOFF_ALT (here 2.0 m AMSL, i.e. underground) it climbs to MIS_TAKEOFF_ALT
            assert b.command(22, nan, nan, nan, nan, nan, nan, 2.0) == 0 and b.mode()[1] == "AUTO.TAKEOFF"
            b.step(50)
            assert b.sitl.veh.vehicle_state().position_m[0, 2] < 0.1  # nothing happens disarmed
            assert b.sitl.landed_state() == 1  # still MAV_LANDED_STATE_ON_GROUND
            assert b.command(400, 1.0) == 0
            target = PX4.params["MIS_TAKEOFF_ALT"].value
        else:
            assert b.command(22, 0, 0, 0, nan, 0, 0, 1.5) == 4  # disarmed: FAILED (do_user_takeoff)
            assert b.command(176, 1.0, 4.0) == 0 and b.command(400, 1.0) == 0  # GUIDED, armed
            b.mav.command_int_send(1, 1, 6, 22, 0, 0, 0, 0, 0, 0, 0, 0, 1.5)  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            b.sitl.link.wait(0.02)
            acks = [m for m in b.step(3) if m.get_type() == "COMMAND_ACK" and m.command == 22]
            assert acks[-1].result == 2  # COMMAND_INT takes off in MAV_FRAME_GLOBAL_RELATIVE_ALT only: DENIED
            assert b.command(22, 0, 0, 0, nan, 0, 0, 1.5) == 0
            target = 1.5
        assert b.command(511, 245.0, 100000.0) == 0
        assert of(b.step(30), "EXTENDED_SYS_STATE")[-1].landed_state == 3  # MAV_LANDED_STATE_TAKEOFF
        b.step(400)
        z = b.sitl.veh.vehicle_state().position_m[0, 2]
        assert z == pytest.approx(target, abs=0.15) and b.sitl.armed
        assert of(b.step(30), "EXTENDED_SYS_STATE")[-1].landed_state == 2
        # done: PX4 switches to Hold; ArduPilot stays in GUIDED, and a second take-off in the air fails
        assert b.mode()[1] == ("AUTO.LOITER" if autopilot == "px4" else "GUIDED")
        if autopilot == "ardupilot":
            assert b.command(22, 0, 0, 0, nan, 0, 0, 3.0) == 4
    finally:
        b.close()


def test_setpoints_with_target_system_0_are_taken_by_both_autopilots(registry):
    for autopilot in ("px4", "ardupilot"):
        b = Bench(registry, autopilot=autopilot)
        try:
            mask = 3 if autopilot == "px4" else 0
            b.step(20, send=lambda: b.attitude(thrust=0.5, target=0, mask=mask))
            assert b.sitl.target is not None and b.sitl.target["thrust"] == pytest.approx(0.5)
            ext = (1.0, 6.0) if autopilot == "px4" else (1.0, 20.0)
            assert b.command(176, *ext) == 0  # PX4's OFFBOARD needs the stream: it counts
        finally:
            b.close()


def test_ardupilot_rejects_a_partial_rate_mask_and_flies_level_at_zero_climb(registry):
    b = Bench(registry, autopilot="ardupilot", guid_options=8)
    try:
        assert b.command(176, 1.0, 20.0) == 0  # GUIDED_NOGPS
        b.step(30, send=lambda: b.attitude(roll=0.2, thrust=0.5, mask=0))  # all rates given: flown
        assert b.sitl.target is not None and b.sitl.target["roll"] == pytest.approx(0.2, abs=1e-6)
        before = b.sitl.rejected
        b.step(5, send=lambda: b.attitude(roll=0.2, thrust=0.5, mask=3))  # roll + pitch ignored, yaw given: 4.2+ drops it
        assert b.sitl.target is None and b.sitl.guided_level and b.sitl.rejected >= before + 5
        b.step(150)
        vs = b.sitl.veh.vehicle_state()
        assert abs(vs.velocity_m_s[0, 2]) < 0.1  # zero climb, level (mode_guided.init)
        b.step(5, send=lambda: b.attitude(thrust=0.5, mask=7))  # all rates ignored: valid again
        assert b.sitl.target is not None and not b.sitl.guided_level
    finally:
        b.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_heartbeat_base_mode_is_the_firmwares(registry, autopilot):
    b = Bench(registry, autopilot=autopilot)
    try:
        def base() -> int:
            assert b.command(512, 0.0) == 0
            return of(b.got, "HEARTBEAT")[-1].base_mode

        if autopilot == "px4":  # CUSTOM | AUTO | GUIDED | STABILIZE (+ ARMED) in Hold, Offboard, Land
            assert base() == 1 | 4 | 8 | 16 | 128  # AUTO.LOITER
            b.step(20, send=lambda: b.attitude(thrust=0.3))
            assert b.command(176, 1.0, 6.0) == 0 and base() == 1 | 4 | 8 | 16 | 128  # OFFBOARD
            assert b.command(176, 1.0, 3.0) == 0 and base() == 1 | 8 | 16 | 64 | 128  # POSCTL: MANUAL_INPUT, no AUTO
            assert b.command(21) == 0 and base() == 1 | 4 | 8 | 16 | 128  # AUTO.LAND
        else:  # STABILIZE | MANUAL_INPUT | CUSTOM, + GUIDED while the position controller runs
            assert base() == 1 | 8 | 16 | 64 | 128  # LOITER
            assert b.command(176, 1.0, 20.0) == 0 and base() == 1 | 16 | 64 | 128  # GUIDED_NOGPS: no position control
            assert b.command(176, 1.0, 4.0) == 0 and base() == 1 | 8 | 16 | 64 | 128  # GUIDED
    finally:
        b.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_gps_vfr_hud_and_estimator_streams(registry, autopilot):
    b = Bench(registry, autopilot=autopilot)
    try:
        msgs = b.step(60)
        gps, hud = of(msgs, "GPS_RAW_INT"), of(msgs, "VFR_HUD")
        assert len(gps) >= 5 and gps[-1].fix_type == 3 and gps[-1].satellites_visible >= 6
        assert gps[-1].lat == pytest.approx(47.397742e7, abs=2e3) and gps[-1].alt == pytest.approx(490_000, abs=50)
        assert hud and hud[-1].heading == 90 and hud[-1].alt == pytest.approx(490.0, abs=0.05)
        assert hud[-1].groundspeed == pytest.approx(0.0, abs=0.05) and 0 < hud[-1].throttle < 100
        ekf, est = of(b.step(60), "EKF_STATUS_REPORT"), of(b.got, "ESTIMATOR_STATUS")
        from landing.plugins.io_mavlink._link import mavutil

        ml = mavutil().mavlink
        if autopilot == "ardupilot":  # what DroneKit's ekf_ok / is_armable read
            assert ekf and not est and ekf[-1].flags & ml.EKF_PRED_POS_HORIZ_ABS and ekf[-1].flags & ml.EKF_POS_HORIZ_ABS
            assert not ekf[-1].flags & ml.EKF_CONST_POS_MODE
        else:
            assert est and not ekf and est[-1].flags & ml.ESTIMATOR_POS_HORIZ_ABS
    finally:
        b.close()


def test_ardupilot_request_data_stream_sets_rates_px4_ignores_it(registry):
    apm, px4 = Bench(registry, autopilot="ardupilot"), Bench(registry)
    try:
        for b in (apm, px4):
            b.mav.request_data_stream_send(1, 0, 0, 4, 1)  # MAV_DATA_STREAM_ALL at 4 Hz (DroneKit's connect)
            b.sitl.link.wait(0.02)
        att_ap, att_px4 = of(apm.step(200), "ATTITUDE"), of(px4.step(200), "ATTITUDE")
        assert 7 <= len(att_ap) <= 9 and 19 <= len(att_px4) <= 21  # 4 Hz vs the default 10 Hz
        apm.mav.request_data_stream_send(1, 0, 11, 0, 0)  # EXTRA2 (VFR_HUD) stopped
        apm.sitl.link.wait(0.02)
        apm.step(2)
        msgs = apm.step(100)
        assert of(msgs, "VFR_HUD") == [] and of(msgs, "ATTITUDE")
    finally:
        apm.close()
        px4.close()


def test_ardupilot_mission_request_gets_mission_item_and_loiter_unlim_loiters(registry):
    b, px4 = Bench(registry, autopilot="ardupilot"), Bench(registry)
    try:
        b.mav.mission_request_send(1, 1, 0, 0)
        b.sitl.link.wait(0.02)
        msgs = b.step(2)
        item = of(msgs, "MISSION_ITEM")
        assert item and not of(msgs, "MISSION_ITEM_INT") and item[0].x == pytest.approx(47.397742, abs=1e-5)
        assert [str(m.text) for m in of(msgs, "STATUSTEXT")] == ["got MISSION_REQUEST; use MISSION_REQUEST_INT!"]
        assert b.command(176, 1.0, 20.0) == 0
        assert b.command(17) == 0 and b.mode()[1] == "LOITER"  # handle_command_int_packet: set_mode(LOITER)
        assert px4.command(17) == 3  # the emulated PX4 does not handle it
    finally:
        b.close()
        px4.close()


def ftp_request(b, seq: int, opcode: int, data: bytes = b"", session: int = 0, offset: int = 0, size=None):
    head = struct.pack("<HBBBBBBI", seq, session, opcode, len(data) if size is None else size, 0, 0, 0, offset)
    b.mav.file_transfer_protocol_send(0, 1, 1, list((head + data).ljust(251, b"\0")))
    b.sitl.link.wait(0.02)
    out = []
    for m in of(b.step(1), "FILE_TRANSFER_PROTOCOL"):
        p = bytes(m.payload)
        s, sess, op, n, req, burst, _, ofs = struct.unpack_from("<HBBBBBBI", p)
        out.append({"seq": s, "session": sess, "op": op, "req": req, "burst": burst, "offset": ofs,
                    "data": p[12:12 + n], "to": (m.target_system, m.target_component)})
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_ftp_serves_the_parameter_file_as_the_firmware_packs_it(registry, autopilot):
    from MAVProxy.modules.lib.param_ftp import ftp_param_decode  # the reader MAVProxy's `param fetch` uses

    rules = PX4 if autopilot == "px4" else ARDUPILOT
    b = Bench(registry, autopilot=autopilot)
    try:
        b.sitl.params[list(rules.params)[1]] += 1  # one value off its default
        opened = ftp_request(b, 7, 4, b"@PARAM/param.pck?withdefaults=1", session=216)  # the client's number
        assert opened[0]["op"] == 128 and opened[0]["seq"] == 8 and opened[0]["to"] == (255, 190)
        assert opened[0]["session"] == 216
        size = struct.unpack("<I", opened[0]["data"])[0]
        burst = ftp_request(b, 8, 15, session=opened[0]["session"], size=239)  # BurstReadFile from 0
        assert [r["burst"] for r in burst] == [0] * (len(burst) - 1) + [1]
        data = b"".join(r["data"] for r in burst)
        assert len(data) == size and [r["offset"] for r in burst] == [239 * k for k in range(len(burst))]
        pdata = ftp_param_decode(data)
        assert pdata is not None and [n.decode() for n, _, _ in pdata.params] == list(rules.params)
        for (name, value, ptype), (name2, default, _) in zip(pdata.params, pdata.defaults):
            spec = rules.params[name.decode()]
            assert value == pytest.approx(b.sitl.params[name.decode()], rel=1e-6)
            assert default == pytest.approx(spec.value, rel=1e-6)
            assert ptype == {2: 1, 4: 2, 6: 3, 9: 4}[spec.type]  # INT8/16/32 -> 1/2/3, REAL32 -> 4
        eof = ftp_request(b, 20, 5, session=216, offset=size, size=239)  # ReadFile past the end
        assert eof[0]["op"] == 129 and eof[0]["data"] == bytes([6])  # NAK EndOfFile
        part = ftp_request(b, 21, 5, session=216, offset=6, size=10)
        assert part[0]["op"] == 128 and part[0]["data"] == data[6:16]
        assert ftp_request(b, 22, 1, session=216)[0]["op"] == 128  # TerminateSession
        assert ftp_request(b, 23, 5, session=216, size=10)[0]["data"] == bytes([4])  # InvalidSession now
        assert ftp_request(b, 24, 4, b"/etc/passwd")[0]["data"] == bytes([10])  # FileNotFound
        assert ftp_request(b, 25, 3, b"@PARAM")[0]["data"] == bytes([10])  # no directories
        plain = ftp_request(b, 26, 4, b"@PARAM/param.pck?start=2&count=3")
        size = struct.unpack("<I", plain[0]["data"])[0]
        sliced = ftp_param_decode(b"".join(r["data"] for r in ftp_request(b, 27, 15, size=239))[:size])
        assert sliced is None  # MAVProxy insists on the whole list (count 3 != total); the slice itself:
        head = struct.unpack("<HHH", b"".join(r["data"] for r in ftp_request(b, 28, 5, offset=0, size=6)))
        assert head == (0x671B, 3, len(rules.params))
        assert ftp_request(b, 29, 2)[0]["op"] == 128  # ResetSessions
    finally:
        b.close()
