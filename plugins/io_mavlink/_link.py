"""One MAVLink 2 link over pymavlink: open, sign, receive untrusted bytes without crashing.

pymavlink picks its wire protocol at import time from the ``MAVLINK20`` environment
variable, so :func:`mavutil` sets it before the first import and refuses to run on a
pymavlink already imported as MAVLink 1 (it would silently speak v1, which cannot sign).
"""

from __future__ import annotations

import os
import re
import select
from typing import Any

from landing import ConfigError, LinkError

__all__ = ["mavutil", "Link", "parse_key"]

_URL = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):[^:]+:\d+$|^(/dev/|COM)\S+(,\d+)?$")


def mavutil() -> Any:
    """pymavlink's mavutil, speaking MAVLink 2."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil as mu

    if mu.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # someone imported it first without MAVLINK20
        mu.set_dialect(mu.current_dialect)
    if mu.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
        raise LinkError("pymavlink speaks MAVLink 1 in this process; set MAVLINK20=1 in the environment")
    return mu


def parse_key(hex_key: str | None) -> bytes | None:
    """A 32-byte MAVLink 2 signing key from 64 hex digits (None: signing off)."""
    if hex_key is None:
        return None
    try:
        key = bytes.fromhex(hex_key.strip())
    except ValueError:
        raise ConfigError("signing key must be 64 hexadecimal digits (32 bytes), e.g. from "
                          "`python -c \"import secrets; print(secrets.token_hex(32))\"`") from None
    if len(key) != 32:
        raise ConfigError(f"signing key has {len(key)} bytes; MAVLink 2 signing needs 32 (64 hex digits)")
    return key


class Link:
    """A pymavlink connection as one endpoint (our system and component id), optionally signed.

    ``drain()`` returns every well-formed message waiting on the link. Frames that fail to
    decode (bad CRC, bad signature, unsigned while signing is on, garbage) are counted in
    ``rx_errors`` and dropped; they never raise.
    """

    def __init__(self, url: str, *, sysid: int, compid: int, key: bytes | None = None) -> None:
        if not isinstance(url, str) or not _URL.match(url):
            raise ConfigError(f"connection string {url!r} is not understood; use udpin:HOST:PORT (listen), "
                              f"udpout:HOST:PORT (send first), tcp:HOST:PORT, tcpin:HOST:PORT or "
                              f"/dev/ttyUSB0,BAUD (serial)")
        mu = mavutil()
        self.url, self.mu, self.mavlink = url, mu, mu.mavlink
        try:
            self.conn = mu.mavlink_connection(url, source_system=sysid, source_component=compid,
                                              autoreconnect=False)
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open MAVLink link {url}: {exc}; check the address or device and that no other "
                            f"program holds the port") from exc
        self.key = key
        self.rx_errors = 0
        self.mav = self.conn.mav
        self.datagram = isinstance(self.conn, mu.mavudp)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)

    def encoder(self, sysid: int, compid: int) -> Any:
        """A second MAVLink endpoint (another system id) sending over this same link."""
        mav = self.mavlink.MAVLink(self.conn, srcSystem=sysid, srcComponent=compid)
        if self.key is not None:
            mav.signing.secret_key = self.key
            mav.signing.sign_outgoing = True
            mav.signing.link_id = self.mav.signing.link_id
            mav.signing.timestamp = self.mav.signing.timestamp
        return mav

    def fileno(self) -> int | None:
        fd = getattr(self.conn, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    def wait(self, timeout_s: float) -> None:
        """Block until bytes arrive or ``timeout_s`` (wall) passes."""
        fd = self.fileno()
        if timeout_s <= 0:
            return
        if fd is None:
            import time

            time.sleep(min(timeout_s, 0.005))
            return
        try:
            select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            pass  # a closed socket: the next drain reports it

    def drain(self, limit: int = 2000) -> list[Any]:
        """Every decodable message now waiting (at most ``limit``), BAD_DATA counted and dropped."""
        if self.datagram:
            return self._drain_datagrams(limit)
        out: list[Any] = []
        failures = 0
        while len(out) < limit and failures < 64:
            try:
                msg = self.conn.recv_msg()
            except OSError as exc:
                raise LinkError(f"MAVLink link {self.url} failed: {exc}; check the cable, radio or network") from exc
            except Exception:  # noqa: BLE001 - untrusted bytes: any decoder failure is a receive error
                self.rx_errors += 1
                failures += 1
                continue
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                self.rx_errors += 1
                continue
            out.append(msg)
        return out

    def _drain_datagrams(self, limit: int) -> list[Any]:
        # Over UDP a frame never spans two datagrams: whatever is left of one after parsing is a
        # truncated or forged frame, and must not swallow the start of the next datagram.
        out: list[Any] = []
        mav = self.mav
        while len(out) < limit:
            try:
                data = self.conn.recv()
            except OSError as exc:
                raise LinkError(f"MAVLink link {self.url} failed: {exc}; check the network") from exc
            if not data:
                break
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - untrusted bytes: any decoder failure is a receive error
                msgs = []
                self.rx_errors += 1
            if mav.buf_len() > 0:
                self.rx_errors += 1
            mav.buf, mav.buf_index, mav.have_prefix_error = bytearray(), 0, False
            mav.expected_length = self.mavlink.HEADER_LEN_V1 + 2
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    self.rx_errors += 1
                else:
                    out.append(msg)
        return out

    @property
    def bad_signatures(self) -> int:
        s = self.mav.signing
        return int(s.badsig_count + s.reject_count)

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass  # already gone; nothing to release
