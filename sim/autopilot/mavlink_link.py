"""MAVLink 2 over UDP: the autopilot's socket, parser and peers (pymavlink). I/O only.

Two ways to meet the client; either way the autopilot replies to every address that talks to it
(seen within the last `PEER_TIMEOUT_S`):

- PX4 convention (``listen=False``): started with the client's port P, it sends from its own
  ephemeral socket to 127.0.0.1:P, where the client listens (MAVSDK ``udpin://127.0.0.1:P``).
- Listening (``listen=True``): it binds 127.0.0.1:P itself (P = 0: any free port, read back from
  `local_port`) and keeps the socket, and the client sends to it (MAVSDK
  ``udpout://127.0.0.1:P``). The launcher uses this form: the port is chosen by binding it, so
  nothing can take it before the agent connects, and a taken fixed port fails the bind loudly
  (no SO_REUSEADDR here).

Received bytes go through pymavlink's parser in robust mode: a malformed packet becomes a
"bad data" item that is counted and logged once per kind, never an exception.

Outgoing packets are batched: everything sent during one loop iteration goes out in as few
datagrams as fit `MAX_BATCH_BYTES` when the loop calls `flush()` (MAVLink over UDP allows
several packets per datagram; MAVSDK and pymavlink parse them all). One sendto per iteration
instead of one per message cuts the kernel cost, the main CPU cost of telemetry.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402  (needs MAVLINK20 first)

log = logging.getLogger(__name__)

COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1
PEER_TIMEOUT_S = 5.0  # [s] wall: forget a replying peer after this long without packets
MAX_BATCH_BYTES = 1200  # [B] flush a batch before it grows past this (stays under the MTU)
_MAX_DATAGRAM = 65535


class _Fanout:
    """File-like sink pymavlink writes packed messages to; sends each to every peer."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def write(self, buf: bytes) -> None:
        self._link._queue(buf)


class MavlinkLink:
    """One UDP endpoint speaking MAVLink 2 as (sysid, compid 1)."""

    def __init__(
        self,
        port: int,
        sysid: int,
        host: str = "127.0.0.1",
        log_prefix: Callable[[], str] | str = "",
        *,
        listen: bool = False,
    ) -> None:
        """Bind the socket now (OSError if it cannot be bound); see the module doc for `listen`."""
        self.host = host
        self.target: tuple[str, int] | None = None if listen else (host, int(port))
        self.sysid = int(sysid)
        self.set_log_prefix(log_prefix)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, int(port) if listen else 0))
        except BaseException:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self._port: int = self.sock.getsockname()[1]
        self._closed = False
        self.mav = mavlink.MAVLink(_Fanout(self), srcSystem=self.sysid, srcComponent=COMPONENT_ID)
        self.mav.robust_parsing = True
        self._peers: dict[tuple[str, int], float] = {}  # addr -> wall time of the last packet
        self._pending = bytearray()
        self.counters: dict[str, int] = {"rx": 0, "tx": 0, "bad": 0, "send_errors": 0}
        self._logged: set[str] = set()

    @property
    def local_port(self) -> int:
        return self._port

    def set_log_prefix(self, log_prefix: Callable[[], str] | str) -> None:
        self._prefix = log_prefix if callable(log_prefix) else (lambda: log_prefix)

    def fileno(self) -> int:
        return self.sock.fileno()

    def log_once(self, key: str, level: int, text: str) -> None:
        """Log `text` the first time `key` is seen; later occurrences only count."""
        self.counters[key] = self.counters.get(key, 0) + 1
        if key not in self._logged:
            self._logged.add(key)
            log.log(level, "%s%s (logged once; counted as %r)", self._prefix(), text, key)

    def _queue(self, buf: bytes) -> None:
        if len(self._pending) + len(buf) > MAX_BATCH_BYTES:
            self.flush()
        self._pending += buf

    def flush(self) -> None:
        """Send the queued packets (call once per loop iteration)."""
        if self._pending:
            data = bytes(self._pending)
            self._pending.clear()
            self._sendto_all(data)

    def _sendto_all(self, buf: bytes) -> None:
        now = time.monotonic()
        dests = [] if self.target is None else [self.target]
        for addr, seen in list(self._peers.items()):
            if now - seen > PEER_TIMEOUT_S:
                del self._peers[addr]
            elif addr != self.target:
                dests.append(addr)
        for addr in dests:
            try:
                self.sock.sendto(buf, addr)
                self.counters["tx"] += 1
            except OSError as exc:  # e.g. ECONNREFUSED surfacing from ICMP, ENOBUFS
                self.counters["send_errors"] += 1
                self.log_once(f"send_error:{exc.errno}", logging.DEBUG, f"send to {addr} failed: {exc}")

    def send(self, msg) -> None:
        """Pack and queue a pymavlink message object for every peer (sent on `flush`)."""
        self.mav.send(msg)

    def receive(self) -> list:
        """All messages waiting on the socket (non-blocking); bad data counted and dropped."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self.log_once(f"recv_error:{exc.errno}", logging.DEBUG, f"receive failed: {exc}")
                break
            self._peers[addr] = time.monotonic()
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception as exc:  # pymavlink may still raise on odd input
                self.counters["bad"] += 1
                self.log_once("parse_exception", logging.WARNING, f"unparsable packet from {addr}: {exc}")
                continue
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    self.counters["bad"] += 1
                    reason = getattr(msg, "reason", "bad data")
                    self.log_once(f"bad_data:{reason}", logging.WARNING, f"malformed MAVLink from {addr}: {reason}")
                    continue
                self.counters["rx"] += 1
                out.append(msg)
        return out

    def close(self) -> None:
        """Flush and close the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            self.sock.close()
