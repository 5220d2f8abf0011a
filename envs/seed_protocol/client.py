"""The client side of the seed's protocol: ``SeedClient`` and ``replay`` of a recorded session."""

from __future__ import annotations

import json
import socket
import struct
import time
from pathlib import Path

import numpy as np

from .wire import COMMAND_FLOATS, PORT, pack


class SeedClient:
    """A client of any server speaking the protocol, with timeouts and reconnection.

    ``pause_s`` waits after each command without a reply: the original server merges
    commands that arrive within 3 ms (``pipealign serve`` does not need it).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = PORT, timeout_s: float = 10.0,
                 pause_s: float = 0.0, retries: int = 3):
        self.host, self.port = host, port
        self.timeout_s, self.pause_s, self.retries = timeout_s, pause_s, retries
        self._sock: socket.socket | None = None

    def connect(self) -> None:
        self.close()
        last = None
        for attempt in range(self.retries):
            try:
                s = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._sock = s
                return
            except OSError as exc:
                last = exc
                time.sleep(0.2 * (attempt + 1))
        raise ConnectionError(f"no simulator listening at {self.host}:{self.port} "
                              f"({last}); start one with 'pipealign serve' or the seed's "
                              "Unity simulator") from None

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _call(self, payload: bytes, reply_bytes: int) -> bytes | bytearray:
        for attempt in range(2):  # one reconnection on a dropped connection
            if self._sock is None:
                self.connect()
            try:
                self._sock.sendall(payload)
                return _recv_exactly(self._sock, reply_bytes) if reply_bytes else b""
            except (ConnectionError, OSError) as exc:
                self.close()
                if attempt:
                    raise ConnectionError(f"simulator at {self.host}:{self.port}: {exc}") from None
        return b""

    def send(self, op: int, *values: float) -> None:
        self._call(pack(op, *values), 0)
        if self.pause_s:
            time.sleep(self.pause_s)

    def position(self) -> tuple[float, float, float]:
        return struct.unpack("<3f", self._call(pack(2), 12))

    def image(self, height: int, width: int) -> np.ndarray:
        """The frame as (H, W, 3) uint8 RGB, row 0 at the top."""
        data = self._call(pack(0, height, width), height * width * 3)
        return np.frombuffer(data, np.uint8).reshape(height, width, 3)[::-1]


def _recv_exactly(sock: socket.socket, n: int) -> bytearray:
    buf = bytearray(n)
    view = memoryview(buf)
    got = 0
    while got < n:
        k = sock.recv_into(view[got:], n - got)
        if not k:
            raise ConnectionError(f"connection closed after {got} of {n} reply bytes")
        got += k
    return buf


def replay(path: str | Path, host: str = "127.0.0.1", port: int = PORT,
           client: int | None = None) -> int:
    """Send a recorded session (``pipealign serve --record``) to a server again, in order,
    reading each reply; returns how many commands were sent."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the recording ({exc})") from None
    records = []
    for i, line in enumerate(lines, 1):
        try:
            rec = json.loads(line)
            records.append((int(rec["client"]), int(rec["op"]), [float(x) for x in rec["values"]]))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}, line {i}: not a recorded command ({exc})") from None
        if records[-1][1] not in COMMAND_FLOATS:
            raise ValueError(f"{path}, line {i}: unknown op {records[-1][1]}")
    sent = 0
    c = SeedClient(host, port)
    try:
        for who, op, v in records:
            if client is not None and who != client:
                continue
            if op == 0:
                c.image(int(v[0]), int(v[1]))
            elif op == 2:
                c.position()
            else:
                c.send(op, *v)
            sent += 1
    finally:
        c.close()
    return sent
