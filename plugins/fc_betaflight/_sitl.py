"""One Betaflight SITL process: start, configure through its CLI, and step it in lockstep.

All traffic is on 127.0.0.1: UDP state (9003 + offset) and RC (9004 + offset) in, motor
outputs (9002 + offset) out, the CLI on TCP 5761 + offset. Ports are reserved per instance
under an exclusive lock file, so several processes can each run several instances.
"""

from __future__ import annotations

import fcntl
import os
import socket
import struct
import subprocess
import time
import weakref
from pathlib import Path
from typing import Sequence

from landing import LinkError

__all__ = ["Sitl", "STATE", "RC", "MOTORS"]

STATE = struct.Struct("<d3d3d4d3d3dd")  # t, gyro (3), specific force (3), quaternion w x y z, velocity, position, pressure
RC = struct.Struct("<d16H")  # t, 16 channels (1000-2000) AETR, AUX1 ...
MOTORS = struct.Struct("<4f")  # motor outputs 0..1
_UDP_PORTS = (9001, 9002, 9003, 9004)
_TCP_PORTS = tuple(range(5761, 5769))
_SPACING = 20


def _tcp_states(port: int) -> set[str]:
    """States of the TCP sockets bound to local ``port`` (read from /proc, never probed by
    connecting: a connect-and-close breaks the SITL's next client)."""
    want = f":{port:04X}"
    try:
        lines = Path("/proc/net/tcp").read_text().splitlines()[1:]
    except OSError:
        return set()
    return {parts[3] for parts in (ln.split() for ln in lines) if parts[1].endswith(want)}


def _listening(port: int) -> bool:
    return "0A" in _tcp_states(port)


def _end(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def _free(offset: int) -> bool:
    for port in _UDP_PORTS:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port + offset))
        except OSError:
            return False
        finally:
            s.close()
    # any state counts: the firmware binds without SO_REUSEADDR, so a TIME_WAIT left by the
    # previous instance's CLI connection makes its bind fail
    return not any(_tcp_states(p + offset) for p in _TCP_PORTS)


class Sitl:
    """A running SITL in ``workdir`` (its ``eeprom.bin`` lives there)."""

    def __init__(self, binary: Path, workdir: Path, gyro_hz: int, lock_dir: Path, timeout_s: float = 10.0,
                 quantum_us: int = 10) -> None:
        self.binary, self.workdir, self.gyro_hz, self.timeout_s = binary, workdir, gyro_hz, timeout_s
        self.quantum_us = quantum_us
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.proc: subprocess.Popen[bytes] | None = None
        self.offset = -1
        self._lock_dir = lock_dir
        self._motor_sock: socket.socket | None = None
        self._out: socket.socket | None = None

    # ------------------------------------------------------------------ process
    def start(self) -> None:
        """Reserve ports, start the firmware, wait for its CLI port to listen (a port block the
        firmware cannot bind, e.g. taken by another program meanwhile, is skipped)."""
        self._lock_dir.mkdir(parents=True, exist_ok=True)
        tried: set[int] = set()
        with open(self._lock_dir / "ports.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            for _ in range(5):
                self._reserve(tried)
                self._spawn()
                try:
                    self._wait_listening()
                    break
                except LinkError:
                    self._kill()
                    if "failed!!" not in (self.workdir / "sitl.log").read_text(errors="replace"):
                        raise
            else:
                raise LinkError(f"betaflight SITL could not bind its ports in 5 port blocks "
                                f"(see {self.workdir / 'sitl.log'})")
        assert self._motor_sock is not None
        self._motor_sock.settimeout(self.timeout_s)
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def _reserve(self, tried: set[int]) -> None:
        if self._motor_sock is not None:
            self._motor_sock.close()
            self._motor_sock = None
        for k in range(1, 200):
            offset = k * _SPACING
            if offset in tried or not _free(offset):
                continue
            motor = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                motor.bind(("127.0.0.1", 9002 + offset))
            except OSError:
                motor.close()
                continue
            self.offset, self._motor_sock = offset, motor
            tried.add(offset)
            return
        raise LinkError("betaflight: no free port block for a SITL instance on 127.0.0.1 (tried 199)")

    def _kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None

    def _spawn(self) -> None:
        env = {**os.environ, "LANDING_BF_PORT_OFFSET": str(self.offset), "LANDING_BF_GYRO_HZ": str(self.gyro_hz),
               "LANDING_BF_QUANTUM_US": str(self.quantum_us)}
        if getattr(self, "_log", None) is not None:
            self._log.close()
        self._log = open(self.workdir / "sitl.log", "wb")  # this boot's log
        proc = self.proc = subprocess.Popen([str(self.binary), "127.0.0.1"], cwd=self.workdir, env=env,
                                     stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        weakref.finalize(self, _end, proc)  # no firmware outlives a forgotten close() or the interpreter

    def _wait_listening(self) -> None:
        deadline = time.monotonic() + 2 * self.timeout_s
        while not _listening(5761 + self.offset):
            if self.proc is None or self.proc.poll() is not None:
                raise LinkError(f"betaflight SITL exited at start (see {self.workdir / 'sitl.log'})")
            if time.monotonic() > deadline:
                raise LinkError(f"betaflight SITL did not open its CLI port within {self.timeout_s} s "
                                f"(see {self.workdir / 'sitl.log'})")
            time.sleep(0.05)

    def configure(self, commands: Sequence[str]) -> str:
        """Send CLI ``commands`` then ``save`` (the firmware writes eeprom.bin and exits), restart.

        Returns the CLI's replies; a reply with "Invalid" or "ERROR" raises.
        """
        replies = []
        with socket.create_connection(("127.0.0.1", 5761 + self.offset), timeout=self.timeout_s) as cli:
            replies.append(self._enter_cli(cli))
            for cmd in commands:
                cli.sendall(cmd.encode() + b"\r\n")
                reply = self._prompt(cli)
                if "Invalid" in reply or "ERROR" in reply:
                    raise LinkError(f"betaflight CLI rejected '{cmd}': {reply.strip().splitlines()[-2:]}")
                replies.append(reply)
            cli.sendall(b"save\r\n")
            time.sleep(0.5)
        assert self.proc is not None
        try:
            self.proc.wait(timeout=self.timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise LinkError(f"betaflight SITL did not restart after 'save' (see {self.workdir / 'sitl.log'})") from None
        self._spawn()
        self._wait_listening()
        return "".join(replies)

    def _enter_cli(self, cli: socket.socket) -> str:
        """Send '#' until the CLI answers: the SITL drops bytes sent right after the connect
        (about 1 s; longer on a loaded machine)."""
        deadline = time.monotonic() + 3 * self.timeout_s
        cli.settimeout(0.5)
        data = b""
        time.sleep(1.0)
        while time.monotonic() < deadline:
            cli.sendall(b"#")
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                try:
                    chunk = cli.recv(65536)
                except OSError:
                    continue
                if not chunk:
                    raise LinkError("betaflight CLI closed the connection")
                data += chunk
                if data.endswith(b"\r\n# "):
                    cli.settimeout(self.timeout_s)
                    return data.decode(errors="replace")
        raise LinkError(f"betaflight CLI did not answer within {3 * self.timeout_s} s (see {self.workdir / 'sitl.log'})")

    def _prompt(self, cli: socket.socket) -> str:
        data = b""
        deadline = time.monotonic() + self.timeout_s
        while not data.endswith(b"\r\n# "):
            if time.monotonic() > deadline:
                raise LinkError(f"betaflight CLI gave no prompt within {self.timeout_s} s (got {data[-200:]!r})")
            try:
                chunk = cli.recv(65536)
            except OSError as exc:
                raise LinkError(f"betaflight CLI: {exc} (see {self.workdir / 'sitl.log'})") from exc
            if not chunk:
                raise LinkError("betaflight CLI closed the connection")
            data += chunk
        return data.decode(errors="replace")

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None
        for s in (self._motor_sock, self._out):
            if s is not None:
                s.close()
        self._motor_sock = self._out = None
        if getattr(self, "_log", None) is not None:
            self._log.close()
            self._log = None

    # ------------------------------------------------------------------ lockstep
    def drain(self) -> None:
        """Drop motor packets the firmware sent on its own before the lockstep began."""
        assert self._motor_sock is not None
        self._motor_sock.setblocking(False)
        try:
            while True:
                self._motor_sock.recv(64)
        except BlockingIOError:
            pass
        self._motor_sock.settimeout(self.timeout_s)

    def send(self, t_s: float, rc: Sequence[int], state: Sequence[float]) -> None:
        """The RC packet, then the state packet; ``t_s`` is the firmware's deadline (end of the step)."""
        assert self._out is not None
        self._out.sendto(RC.pack(t_s, *rc), ("127.0.0.1", 9004 + self.offset))
        self._out.sendto(STATE.pack(t_s, *state), ("127.0.0.1", 9003 + self.offset))

    def receive(self, t_s: float) -> tuple[float, float, float, float]:
        """The motor outputs the firmware computed by its deadline ``t_s``."""
        assert self._motor_sock is not None
        try:
            data = self._motor_sock.recv(64)
        except socket.timeout:
            alive = self.proc is not None and self.proc.poll() is None
            raise LinkError(f"betaflight SITL sent no motor outputs within {self.timeout_s} s of the state at "
                            f"t = {t_s:.4f} s ({'running' if alive else 'exited'}; see "
                            f"{self.workdir / 'sitl.log'})") from None
        return MOTORS.unpack(data[:16])

    def exchange(self, t_s: float, rc: Sequence[int], state: Sequence[float]) -> tuple[float, float, float, float]:
        self.send(t_s, rc, state)
        return self.receive(t_s)
