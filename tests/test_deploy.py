"""The deploy loop end to end: the SITL in a subprocess (MuJoCo + rpm platform), deploy in this
process, loopback UDP through a fault-injecting proxy; plus the loop's semantics against the
direct simulation, the safety box, and the CLI. Bounded in time.

The landings run in lockstep (``landing sitl --lockstep``: one 10 ms tick per set-point), so
their trajectories do not depend on how busy the machine is. The fault-injection tests run in
real time on purpose: what they check (drops, a decimated stream, cuts, the failsafe reaction
within 1 s) is the real-time behaviour, with tolerances set by the timeouts they test.
"""

from __future__ import annotations

import csv
import json
import math
import random
import re
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

import landing
from landing.artifacts import EpisodeLog
from landing.deploy.build import run_deploy
from landing.deploy.loop import LOG_FIELDS, fly
from landing.deploy.safety import DeployConfig
from landing.registry import build_registry
from landing.types import HUMMINGBIRD, PlatformGeometry, Setpoints
from landing.vehicle.simulated import SimulatedVehicle
from landing.testing import SitlProcess
from landing.testing import free_udp_port as free_port

pytest.importorskip("mujoco", reason="the e2e tests fly the MuJoCo simulator")
pytest.importorskip("pymavlink", reason="pymavlink is not installed")

from landing.plugins.io_mavlink import MavlinkConfig  # noqa: E402
from landing.plugins.io_sim import SimIOConfig  # noqa: E402

SPEED = 3.0  # emulated seconds per wall second: a 21 s landing takes 7 s
CASE = landing.get_case("simulation-rpm1.6")
HALF = CASE.platform_size_m / 2


@pytest.fixture(scope="module")
def registry():
    return build_registry()


class Sitl(SitlProcess):
    """``landing sitl`` serving udpin on a free loopback port, the platform on its own port (the
    default) or, with ``same_link``, on the vehicle's (what the proxy relays)."""

    def __init__(self, *args: str, speed: float = SPEED, lockstep: bool = False, same_link: bool = False) -> None:
        self.port, self.platform_port = free_port(), free_port()
        self.platform_url = None if same_link else f"udpout:127.0.0.1:{self.platform_port}"  # deploy's end
        # lockstep: a tick waits up to 30 s for its set-point, far beyond any scheduling stall
        lock = ["--lockstep", "--lockstep-timeout", "30"] if lockstep else []
        plat = "same" if same_link else f"udpin:127.0.0.1:{self.platform_port}"
        super().__init__("--listen", f"udpin:127.0.0.1:{self.port}", "--platform-listen", plat, "--speed", str(speed),
                         *lock, *args)


class Proxy(threading.Thread):
    """A UDP relay between deploy and the SITL that drops, decimates, cuts and pollutes traffic.

    Datagrams are whole MAVLink 2 frames; the proxy reads the system id, message id and (for
    LOCAL_POSITION_NED) time_boot_ms from the header to decide.
    """

    def __init__(self, sitl_port: int, *, drop: float = 0.0, keep_state: float = 1.0, garbage_hz: float = 0.0,
                 cut_state_after_s: float | None = None, cut_downlink_after_s: float | None = None,
                 cut_uplink_after_s: float | None = None, seed: int = 0, crowd_hz: float = 0.0) -> None:
        super().__init__(daemon=True)
        self.near = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.near.bind(("127.0.0.1", 0))
        self.far = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.far.bind(("127.0.0.1", 0))
        self.sitl = ("127.0.0.1", sitl_port)
        self.url = f"udpout:127.0.0.1:{self.near.getsockname()[1]}"
        self.drop, self.keep_state, self.garbage_hz = drop, keep_state, garbage_hz
        self.cut_state_after_s, self.cut_uplink_after_s = cut_state_after_s, cut_uplink_after_s
        self.cut_downlink_after_s = cut_downlink_after_s
        self.rng = random.Random(seed)
        self.crowd_hz = crowd_hz
        self.crowd_down, self.crowd_up = crowd_frames() if crowd_hz else ([], [])
        self.client = None
        self.counts: dict[tuple[int, int], int] = {}
        self.stamp = 0.0  # latest vehicle time_boot_ms seen (s)
        self.engaged_at: float | None = None  # vehicle time the autopilot accepted the first DO_SET_MODE
        self.cut_at: float | None = None
        self.stopped = False
        self.start()

    @staticmethod
    def header(data: bytes) -> tuple[int, int] | None:
        if len(data) < 12 or data[0] != 0xFD:
            return None
        return data[5], data[7] | data[8] << 8 | data[9] << 16

    def _down(self, data: bytes) -> bool:
        """Forward this SITL -> deploy datagram?"""
        h = self.header(data)
        if h is None:
            return True
        sysid, msgid = h
        if msgid == 32 and sysid == 1 and len(data) >= 14:
            self.stamp = struct.unpack_from("<I", data, 10)[0] / 1000.0
        if msgid == 77 and sysid == 1 and self.engaged_at is None:
            # COMMAND_ACK payload: command (uint16), result (uint8); MAVLink 2 drops trailing zeros
            payload = data[10:10 + data[1]] + bytes(3)
            if struct.unpack_from("<H", payload)[0] == 176 and payload[2] == 0:
                self.engaged_at = self.stamp
        if self.cut_downlink_after_s is not None and self.engaged_at is not None \
                and self.stamp >= self.engaged_at + self.cut_downlink_after_s:
            if self.cut_at is None:
                self.cut_at = self.stamp
            return False  # the whole link from the vehicle is gone
        if msgid in (30, 32):
            if self.cut_state_after_s is not None and self.engaged_at is not None \
                    and self.stamp >= self.engaged_at + self.cut_state_after_s:
                if self.cut_at is None:
                    self.cut_at = self.stamp
                return False
            n = self.counts.get(h, 0)
            self.counts[h] = n + 1
            if math.floor((n + 1) * self.keep_state) == math.floor(n * self.keep_state):
                return False  # decimation: e.g. 0.6 turns a 100 Hz stream into 60 Hz
        return self.rng.random() >= self.drop

    def _up(self, data: bytes) -> bool:
        if self.cut_uplink_after_s is not None and self.engaged_at is not None \
                and self.stamp >= self.engaged_at + self.cut_uplink_after_s:
            return False
        return self.rng.random() >= self.drop

    def run(self) -> None:
        next_garbage = time.monotonic()
        next_crowd = 0.0  # vehicle time: the crowd's traffic follows the simulation, not the wall clock
        k = 0
        while not self.stopped:
            ready, _, _ = select.select([self.near, self.far], [], [], 0.005)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.near:
                    self.client = addr
                    if self._up(data):
                        self.far.sendto(data, self.sitl)
                elif self.client is not None and self._down(data):
                    self.near.sendto(data, self.client)
            if self.garbage_hz and self.client is not None and time.monotonic() >= next_garbage:
                next_garbage += 1.0 / self.garbage_hz
                junk = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 120)))
                if self.rng.random() < 0.5:
                    junk = b"\xfd" + junk  # looks like the start of a MAVLink 2 frame
                self.near.sendto(junk, self.client)
                self.far.sendto(junk, self.sitl)
            while self.crowd_hz and self.client is not None and self.stamp >= next_crowd:
                next_crowd = max(next_crowd + 1.0 / self.crowd_hz, self.stamp - 1.0)
                self.near.sendto(self.crowd_down[k % len(self.crowd_down)], self.client)
                self.far.sendto(self.crowd_up[k % len(self.crowd_up)], self.sitl)
                k += 1

    def close(self) -> None:
        self.stopped = True
        self.join(2)
        self.near.close()
        self.far.close()


def crowd_frames() -> tuple[list[bytes], list[bytes]]:
    """Other systems and components on the link: a second ground station (254/190), a second
    PX4 vehicle (system 3) with its own position and acknowledgements, and a camera on the
    vehicle's own system (1/100). Down: what deploy hears from them; up: what the SITL does."""
    from landing.plugins.io_mavlink._link import mavutil

    ml = mavutil().mavlink

    def enc(sysid: int, compid: int) -> Any:
        return ml.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    gcs, other, camera = enc(254, 190), enc(3, 1), enc(1, 100)
    down = [(gcs, gcs.heartbeat_encode(6, 8, 0, 0, 4)), (other, other.heartbeat_encode(2, 12, 129, 6 << 16, 4)),
            (other, other.local_position_ned_encode(0, 30.0, 30.0, -5.0, 1.0, 1.0, 0.0)),
            (other, other.command_ack_encode(176, 0, 0, 0, 255, 190)),  # another vehicle "accepts" our request
            (camera, camera.heartbeat_encode(30, 8, 0, 0, 4)), (camera, camera.command_ack_encode(400, 0, 0, 0, 255, 190)),
            (other, other.attitude_encode(0, 0.5, 0.5, 0.5, 0, 0, 0)),
            (gcs, gcs.set_attitude_target_encode(0, 3, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.9))]
    up = [(gcs, gcs.heartbeat_encode(6, 8, 0, 0, 4)),
          (gcs, gcs.set_attitude_target_encode(0, 3, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.9)),
          (gcs, gcs.command_long_encode(3, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)),  # disarm the *other* vehicle
          (camera, camera.heartbeat_encode(30, 8, 0, 0, 4)),
          (gcs, gcs.param_request_read_encode(3, 1, b"MPC_LAND_SPEED", -1))]
    return [bytes(m.pack(e)) for e, m in down], [bytes(m.pack(e)) for e, m in up]


def mavlink_io(lockstep: bool = False, **kw) -> MavlinkConfig:
    # generous start-up waits: with 30 % of the messages dropped and a busy CI machine, the default
    # 5 s (scaled by the speed-up) can pass without a heartbeat getting through; what these tests
    # check is the flight, not the start-up timeout (tests/plugins/test_io_mavlink.py has that)
    kw = {"heartbeat_timeout_s": 30.0, "state_timeout_s": 30.0, "time_scale": SPEED, **kw}
    if lockstep:
        kw.update(lockstep=True, lockstep_timeout_s=30.0)
    return MavlinkConfig(**kw)


def read_log(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def assert_no_late_tick_before(sitl: "Sitl", t_s: float) -> None:
    """Lockstep: no tick under external control flew an older set-point before ``t_s`` (after the
    touchdown deploy cuts the thrust, disarms and stops streaming, so ticks after it may be late)."""
    line = next(ln for ln in sitl.lines if ln.startswith("landing sitl done"))
    late = [int(k) for k in re.search(r"\(first: \[([\d, ]*)\]\)", line).group(1).split(",") if k.strip()]
    assert "lockstep: 0 ticks timed out" in line and all(k >= round(t_s * 100) for k in late), line


def assert_touchdown_inside(rows: list[dict[str, str]]) -> None:
    last = rows[-1]
    assert last["touchdown"] == "1"
    dx = float(last["vehicle_x_m"]) - float(last["platform_x_m"])
    dy = float(last["vehicle_y_m"]) - float(last["platform_y_m"])
    assert abs(dx) <= HALF and abs(dy) <= HALF, (dx, dy)
    assert sum(r["touchdown"] == "1" for r in rows) == 1


# ------------------------------------------------------------------ end to end over loopback UDP


def test_pi_lands_on_the_moving_platform_over_udp(registry, tmp_path):
    sitl = Sitl("--start", "1.5,-1.0,2.5", "--seed", "3", lockstep=True)
    try:
        s = run_deploy(registry, io_name="mavlink", io_config=mavlink_io(lockstep=True, platform_connect=sitl.platform_url),
                       connect=f"udpout:127.0.0.1:{sitl.port}", controller="pi", out=tmp_path)
    finally:
        sitl.close()
    assert s["success"] and s["touchdown_error_m"] < HALF, s
    assert s["failsafe_events"] == [] and s["time_to_touchdown_s"] == pytest.approx(21, abs=1.5)
    # lockstep: every 10 ms tick flew the set-point answering its own state sample
    assert s["state_rate_hz"] == pytest.approx(100.0, abs=0.5) and s["events"][-1]["detail"] == "thrust cut and disarmed"
    rows = read_log(tmp_path / "flight.csv")
    assert_touchdown_inside(rows)
    assert {r["mode"] for r in rows} == {"OFFBOARD"}
    # the platform moved under the vehicle during the approach (rpm at 1.6 m/s peak)
    px = [float(r["platform_x_m"]) for r in rows]
    assert max(px) - min(px) > 1.0
    assert json.loads((tmp_path / "deploy.json").read_text())["success"] is True
    assert sitl.said("mode OFFBOARD") and sitl.said("disarmed")
    assert_no_late_tick_before(sitl, s["time_to_touchdown_s"])


def test_tiny_agent_flies_to_an_episode_end_on_ardupilot(registry, tmp_path):
    from landing.runs.config import load_run_config
    from landing.runs.train_seeds import train

    train_cfg = {"success_needed": 5, "success_window": 10, "max_episodes_per_step": 3, "eps_hold_episodes": 2,
                 "eps_end_episode": 4}
    cfg = load_run_config(registry, {}, {}, {"seeds": 1, "train": train_cfg})
    run_dir = tmp_path / "run"
    train(registry, cfg, run_dir)
    sitl = Sitl("--autopilot", "ardupilot", "--start", "0.8,0.6,1.6", "--seed", "5", lockstep=True)
    try:
        s = run_deploy(registry, io_name="mavlink",
                       io_config=mavlink_io(lockstep=True, set_guid_options=True, platform_connect=sitl.platform_url),
                       connect=f"udpout:127.0.0.1:{sitl.port}", run_dir=run_dir, out=tmp_path / "deploy",
                       config=DeployConfig(t_max_s=12.0))
    finally:
        sitl.close()
    assert s["end"] in ("touchdown", "missed_platform", "timeout"), s
    assert s["controller"].startswith("run (seed 0)") and s["case"] == CASE.name
    rows = read_log(tmp_path / "deploy" / "flight.csv")
    assert len(rows) > 100 and {r["mode"] for r in rows} == {"GUIDED_NOGPS"}
    assert (tmp_path / "deploy" / "deploy.json").exists()
    if s["touchdown"]:
        assert rows[-1]["touchdown"] == "1"
    assert sitl.said("mode GUIDED_NOGPS")


# ------------------------------------------------------------------ fault injection


def fly_through(registry, tmp_path, proxy_kw: dict, sitl_args=("--start", "1.2,-0.8,1.6", "--seed", "4"),
                config: DeployConfig = DeployConfig()):
    sitl = Sitl(*sitl_args, same_link=True)  # the proxy relays one link: the platform's stream crosses it too
    proxy = Proxy(sitl.port, **proxy_kw)
    try:
        s = run_deploy(registry, io_name="mavlink", io_config=mavlink_io(), connect=proxy.url, controller="pi",
                       out=tmp_path, config=config)
    finally:
        proxy.close()
        sitl.close()
    return s, proxy, sitl


def test_30_percent_drops_both_ways_and_garbage_still_land(registry, tmp_path):
    s, proxy, _ = fly_through(registry, tmp_path, {"drop": 0.3, "garbage_hz": 40.0, "seed": 1})
    assert s["success"], s
    assert s["failsafe_events"] == [] and 55 < s["state_rate_hz"] < 75  # 70 % of 100 Hz arrives
    assert s["rx_errors"] > 50  # the garbage reached the loop and was counted, not fatal
    assert_touchdown_inside(read_log(tmp_path / "flight.csv"))


def test_state_at_60_hz_still_lands(registry, tmp_path):
    s, _, _ = fly_through(registry, tmp_path, {"keep_state": 0.6})
    assert s["success"], s
    assert 50 < s["state_rate_hz"] < 61 and s["failsafe_events"] == []
    assert_touchdown_inside(read_log(tmp_path / "flight.csv"))


@pytest.mark.parametrize("cut", ["state", "downlink"])
def test_state_stream_or_link_cut_mid_approach_fails_safe_within_1_s(registry, tmp_path, cut):
    s, proxy, sitl = fly_through(registry, tmp_path, {f"cut_{cut}_after_s": 3.0})
    assert proxy.cut_at is not None and s["end"] == "failsafe", s
    event = s["failsafe_events"][0]
    assert event["kind"] in ("stale_vehicle", "stale_platform", "link_lost")
    reaction = event["stamp_s"] - proxy.cut_at
    assert 0.4 < reaction <= 1.0, reaction  # stale after 0.5 s, commanded at once
    if cut == "state":  # heartbeats and acknowledgements still come through
        assert event["action"] == "requested AUTO.LOITER: accepted"
    else:  # nothing comes back, but the request still reaches the autopilot
        assert event["action"].startswith("requested AUTO.LOITER: no answer")
    rows = read_log(tmp_path / "flight.csv")
    assert rows[-1]["stale_vehicle"] == "1" or rows[-1]["stale_platform"] == "1"
    time.sleep(0.2)
    assert sitl.said("mode AUTO.LOITER")


def test_lost_uplink_makes_the_autopilot_fail_safe_and_deploy_let_go(registry, tmp_path):
    s, proxy, sitl = fly_through(registry, tmp_path, {"cut_uplink_after_s": 2.0})
    kinds = [e["kind"] for e in s["failsafe_events"]]
    # the autopilot flies its last set-point until its timeout: on a loaded machine the vehicle can
    # leave the fly box first, and the loop's fallback engages (its commands cannot arrive either)
    assert s["end"] == "takeover" and kinds[-1] == "takeover", s
    assert set(kinds) <= {"fly_box", "fly_box_reentry", "takeover"}, kinds
    assert sitl.said("offboard lost, failsafe: AUTO.LOITER")
    # the autopilot's timeout (COM_OF_LOSS_T 1 s) and one heartbeat period bound the reaction
    assert s["failsafe_events"][-1]["stamp_s"] - (proxy.engaged_at + 2.0) < 2.6


# ------------------------------------------------------------------ the same manoeuvre, three ways


class Manoeuvre:
    """A scripted open-loop controller: pitch, then roll, then pitch back, while the yaw PID turns.

    25 Hz, a divisor of the 100 Hz sensing rate, so that its ticks fall on sensing ticks in both
    loops: at the case's f_ag (22.92 Hz) the deploy loop applies each change at the next state
    sample, up to 10 ms after the simulation does, which alone moves this manoeuvre ~3 cm in 4 s.
    """

    rate_hz = 25.0

    def __init__(self) -> None:
        self.k = 0
        self.resets = 0

    def reset(self, mask) -> None:
        self.k = 0
        self.resets += 1

    def __call__(self, rel, sp: Setpoints) -> Setpoints:
        d = CASE.delta_theta_rad
        k, self.k = self.k, self.k + 1
        pitch = d if k < 20 else (-d if 40 <= k < 60 else 0.0)
        roll = -2 * d if 20 <= k < 45 else 0.0
        return Setpoints(np.full(1, roll), np.full(1, pitch), np.full(1, CASE.v_z_ref_m_s),
                         np.full(1, CASE.eval_yaw_rel_rad))


def direct_trajectory(registry, controller, start, seed: int, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The evaluation's loop (run_trials for one vehicle) on SimulatedVehicle, recorded at every
    10 ms sensing tick: settle, then the controller at its rate on the latest observation."""
    geometry = PlatformGeometry(size_xy_m=CASE.platform_size_m)
    sim = registry.build("simulator", "mujoco", None, n_envs=1, vehicle=HUMMINGBIRD, platform=geometry,
                         timestep_s=0.002, gravity_m_s2=9.8, seed=seed)
    motion = registry.build("platform_motion", "rpm", None, n_envs=1, case=CASE)
    veh = SimulatedVehicle(sim, motion, vehicle=HUMMINGBIRD, platform=geometry, agent_rate_hz=controller.rate_hz,
                           seed=seed)
    one = np.ones(1, dtype=bool)
    sp = Setpoints.hold(1, CASE.v_z_ref_m_s, CASE.eval_yaw_rel_rad)
    veh.reset(one, np.asarray([start]), 0.0, sp)
    controller.reset(one)
    tick = 1.0 / controller.rate_hz
    next_tick = veh.settle_intervals * tick
    t, pos, plat = [0.0], [veh.vehicle_state().position_m[0].copy()], [veh.platform_state().position_m[0]]
    while veh.t_local[0] < duration_s:
        if veh.t_local[0] >= next_tick - 1e-6:
            if next_tick == veh.settle_intervals * tick:
                veh.begin_episode(one)  # end of the settle, as run_trials does
            sp = controller(veh.observation, sp)
            next_tick += tick
        veh.advance(sp, duration_s=0.01)
        t.append(float(veh.t_local[0]))
        pos.append(veh.vehicle_state().position_m[0].copy())
        plat.append(veh.platform_state().position_m[0])
    sim.close()
    direct_trajectory.platform = np.asarray(plat)
    return np.asarray(t), np.asarray(pos)


def logged(rows) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([float(r["t_s"]) for r in rows]),
            np.array([[float(r[f"vehicle_{a}_m"]) for a in "xyz"] for r in rows]))


def deviation(t_log, p_log, t_ref, p_ref) -> float:
    ref = np.stack([np.interp(t_log, t_ref, p_ref[:, i]) for i in range(3)], axis=1)
    return float(np.abs(p_log - ref).max())


START, SEED = (0.8, -0.6, 2.0), 11


def test_deploy_loop_reproduces_the_simulation_exactly_through_the_sim_io(registry, tmp_path):
    """Through the ``sim`` I/O the deploy loop is the evaluation's loop: the v_z and yaw PIDs it runs
    and the controller timing it keeps give the simulated vehicle's own trajectory, to rounding."""
    for make in (Manoeuvre, lambda: registry.build("controller", "pi", None, case=CASE, n_envs=1)):
        io = registry.build("vehicle_io", "sim", SimIOConfig(start_m=START, seed=SEED), case=CASE, registry=registry)
        log = EpisodeLog(tmp_path / "sim.csv", LOG_FIELDS)
        fly(io, make(), CASE, config=DeployConfig(t_max_s=4.0), log=log)
        log.close()
        io.close()
        t_ref, p_ref = direct_trajectory(registry, make(), START, SEED, 4.2)
        t_log, p_log = logged(read_log(tmp_path / "sim.csv"))
        assert deviation(t_log, p_log, t_ref, p_ref) < 2e-5  # the log's 5-decimal rounding
        assert np.abs(p_log[-1] - p_log[0]).max() > 0.3  # it did fly somewhere


def fly_manoeuvre(registry, tmp_path, *, lockstep: bool) -> tuple[dict, list, "Sitl"]:
    # lockstep: the platform on its own link (the default); real time: on the vehicle's link, the
    # setting this test's measured bound was made with
    sitl = Sitl("--start", ",".join(map(str, START)), "--seed", str(SEED), speed=1.0, lockstep=lockstep,
                same_link=not lockstep)
    try:
        io = registry.build("vehicle_io", "mavlink", mavlink_io(lockstep=lockstep, time_scale=1.0,
                                                                platform_connect=sitl.platform_url),
                            case=CASE, connect=f"udpout:127.0.0.1:{sitl.port}")
        log = EpisodeLog(tmp_path / "mav.csv", LOG_FIELDS)
        s = fly(io, Manoeuvre(), CASE, config=DeployConfig(t_max_s=4.0), log=log)
        log.close()
        io.close()
    finally:
        sitl.close()
    return s, read_log(tmp_path / "mav.csv"), sitl


def test_mavlink_sitl_trajectory_in_lockstep_is_the_direct_simulation(registry, tmp_path):
    """The same manoeuvre through deploy -> UDP -> SITL in lockstep and through SimulatedVehicle.

    In lockstep every tick flies the set-point computed from its own state sample, as the
    simulation does, whatever the machine's load: the only difference left is the link's
    float32 values (1e-7 relative; about 5 um over these 4 s) and the log's 5 decimals.
    """
    s, rows, sitl = fly_manoeuvre(registry, tmp_path, lockstep=True)
    assert s["end"] == "timeout" and s["failsafe_events"] == []
    t_ref, p_ref = direct_trajectory(registry, Manoeuvre(), START, SEED, 4.2)
    t_log, p_log = logged(rows)
    assert np.abs(p_log[0] - np.asarray(START)).max() < 1e-4  # the SITL starts frozen at the trial's state
    dev = deviation(t_log, p_log, t_ref, p_ref)
    assert dev < 2e-4, (dev, sitl.lines[-1])
    plat_log = np.array([[float(r[f"platform_{a}_m"]) for a in "xyz"] for r in rows])
    # the platform's own stream, stamped by the same emulated clock: no extrapolation gap is left
    assert deviation(t_log, plat_log, t_ref, direct_trajectory.platform) < 1e-4
    assert np.abs(p_log[-1] - p_log[0]).max() > 0.3
    assert_no_late_tick_before(sitl, 4.0)


def test_other_systems_and_components_on_the_link_change_nothing(registry, tmp_path):
    """A second ground station, a second vehicle and a camera talk on the link (50 frames per
    simulated second each way, some of them acknowledgements and set-points that are not ours): in lockstep the
    manoeuvre is still the direct simulation's, and the strangers are counted, not obeyed."""
    sitl = Sitl("--start", ",".join(map(str, START)), "--seed", str(SEED), speed=1.0, lockstep=True, same_link=True)
    proxy = Proxy(sitl.port, crowd_hz=50.0)
    try:
        io = registry.build("vehicle_io", "mavlink", mavlink_io(lockstep=True, time_scale=1.0), case=CASE,
                            connect=proxy.url)
        log = EpisodeLog(tmp_path / "mav.csv", LOG_FIELDS)
        s = fly(io, Manoeuvre(), CASE, config=DeployConfig(t_max_s=4.0), log=log)
        log.close()
        other = io.other_heartbeats
        io.close()
    finally:
        proxy.close()
        sitl.close()
    assert s["end"] == "timeout" and s["failsafe_events"] == [] and s["rejected"] > 100, s
    assert {(3, 1), (1, 100)} <= other  # heard, named in a no-heartbeat hint, never followed
    t_ref, p_ref = direct_trajectory(registry, Manoeuvre(), START, SEED, 4.2)
    t_log, p_log = logged(read_log(tmp_path / "mav.csv"))
    assert deviation(t_log, p_log, t_ref, p_ref) < 2e-4
    assert_no_late_tick_before(sitl, 4.0)
    assert int(re.search(r"(\d+) messages ignored", sitl.lines[-1]).group(1)) > 50  # the strangers' uplink


def test_mavlink_sitl_trajectory_agrees_with_the_direct_simulation_in_real_time(registry, tmp_path):
    """The same manoeuvre in real time (the default for people): set-points that miss their 10 ms
    tick (the SITL, like an autopilot, does not wait) fly one tick late, and the open-loop turn
    integrates them. Measured on the shared 2-core machine: 0 or 1 misses and < 1 mm when quiet;
    13 to 32 misses cost 2 to 30 mm, 216 misses (load average 9) 25 cm, i.e. at most ~1.2 mm
    per miss. So the bound is 1 cm plus 1.5 mm per miss the SITL counted, and at most half the
    ticks may miss: a frame or sign error (metres) fails it on any machine.
    """
    s, rows, sitl = fly_manoeuvre(registry, tmp_path, lockstep=False)
    assert s["end"] == "timeout" and s["failsafe_events"] == []
    t_ref, p_ref = direct_trajectory(registry, Manoeuvre(), START, SEED, 4.2)
    t_log, p_log = logged(rows)
    assert np.abs(p_log[0] - np.asarray(START)).max() < 1e-4
    dev = deviation(t_log, p_log, t_ref, p_ref)
    done = next(ln for ln in sitl.lines if ln.startswith("landing sitl done"))
    ticks, late = (int(w) for w in re.match(r"landing sitl done: (\d+) ticks .*?, (\d+) flew", done).groups())
    assert late <= ticks / 2 and dev < 0.01 + 0.0015 * late, (dev, done)
    # receipt-time scheduling jitter of the platform's own stream (tens of ms at up to 1.6 m/s on a
    # busy machine) bounds this; a frame or sign error of the platform would be metres
    plat_log = np.array([[float(r[f"platform_{a}_m"]) for a in "xyz"] for r in rows])
    assert deviation(t_log, plat_log, t_ref, direct_trajectory.platform) < 0.25
    assert np.abs(p_log[-1] - p_log[0]).max() > 0.3


# ------------------------------------------------------------------ safety on the simulated vehicle


class Runaway:
    """Asks for far more than theta_max toward +x, forever."""

    rate_hz = CASE.f_ag_hz

    def __init__(self) -> None:
        self.resets = 0

    def reset(self, mask) -> None:
        self.resets += 1

    def __call__(self, rel, sp):
        return Setpoints(np.zeros(1), np.full(1, 1.0), np.zeros(1), np.full(1, CASE.eval_yaw_rel_rad))


def test_fly_box_fallback_brings_the_vehicle_back_before_handing_control_back(registry, tmp_path):
    io = registry.build("vehicle_io", "sim", SimIOConfig(start_m=(2.0, 0.0, 2.5), seed=1, platform="static"),
                        case=CASE, registry=registry)
    log = EpisodeLog(tmp_path / "flight.csv", LOG_FIELDS)
    ctrl = Runaway()
    s = fly(io, ctrl, CASE, config=DeployConfig(t_max_s=20.0), log=log)
    log.close()
    io.close()
    rows = read_log(tmp_path / "flight.csv")
    pitch = np.array([float(r["pitch_sp_rad"]) for r in rows])
    assert pitch.max() == pytest.approx(CASE.theta_max_rad, abs=1e-5)  # 1 rad asked, theta_max sent
    kinds = [e["kind"] for e in s["failsafe_events"]]
    assert kinds[:2] == ["fly_box", "fly_box_reentry"] and ctrl.resets >= 2
    x = np.array([float(r["vehicle_x_m"]) for r in rows])
    fallback = np.array([r["fallback"] == "1" for r in rows])
    handed_back = np.flatnonzero(fallback[:-1] & ~fallback[1:])
    assert len(handed_back) and np.all(x[handed_back + 1] <= CASE.x_max_m - DeployConfig().reentry_margin_m + 1e-9)
    assert x.max() < CASE.x_max_m + 2.0  # the fallback stops the run-away within the margin


# ------------------------------------------------------------------ the command


def test_deploy_command_prints_json_and_errors_in_one_line(registry, tmp_path):
    from landing.cli.deploy import deploy_cmd
    from landing.cli.main import cli

    if "deploy" not in cli.commands:
        cli.add_command(deploy_cmd)
    r = CliRunner().invoke(cli, ["deploy", "--io", "sim", "--controller", "pi", "--out", str(tmp_path / "d"),
                                 "--json"], obj=None)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert {"success", "touchdown_error_m", "time_to_touchdown_s", "failsafe_events"} <= set(out)
    assert (tmp_path / "d" / "flight.csv").exists()
    proc = subprocess.run([sys.executable, "-c", "import sys; from landing.cli import cli, main; "
                           "from landing.cli_deploy import deploy_cmd; cli.add_command(deploy_cmd); main(sys.argv[1:])",
                           "deploy", "--controller", "pi", "--out", str(tmp_path / "e")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stderr.strip().count("\n") == 0
    assert "needs a connection string: --connect" in proc.stderr
