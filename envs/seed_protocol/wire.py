"""The seed's wire format: commands of little-endian float32 values, the first the opcode.

Each op has a fixed length (``COMMAND_FLOATS``); ``docs/seed.md`` lists the ops. Replies: op 0
an RGB24 image, W*H*3 bytes, bottom row first; op 2 three float32 (x, y mm, rotation deg).
"""

from __future__ import annotations

import math
import struct

PORT = 55001
READ_BYTES = 28  # the original server's read size
COMMAND_FLOATS = {0: 3, 1: 7, 2: 1, 3: 2, 4: 2, 5: 4, 6: 2, 7: 2}
OP_NAMES = {0: "image", 1: "robot", 2: "position", 3: "effect", 4: "laser", 5: "set_position",
            6: "move_vertical", 7: "move_horizontal"}


def pack(op: int, *values: float) -> bytes:
    """One command on the wire: its op's float32 values, little-endian (missing ones 0)."""
    n = COMMAND_FLOATS[op]
    vals = [float(op), *values][:n]
    return struct.pack(f"<{n}f", *(vals + [0.0] * (n - len(vals))))


class ProtocolError(ValueError):
    """A command that must be refused; the message says why."""


class CommandParser:
    """Splits a byte stream into commands ``(op, values)``.

    ``feed(data)`` returns the complete commands in ``data`` plus what was buffered; an
    incomplete tail waits for the next read. With ``merge_reads`` only the first command of
    each read counts and the rest is dropped, as the original server does.
    """

    def __init__(self, merge_reads: bool = False):
        self.merge_reads = merge_reads
        self._buf = b""
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[tuple[int, tuple[float, ...]]]:
        buf = self._buf + data
        out: list[tuple[int, tuple[float, ...]]] = []
        pos = 0
        while len(buf) - pos >= 4:
            (code,) = struct.unpack_from("<f", buf, pos)
            op = int(code) if math.isfinite(code) and code == int(code) else -1
            if op not in COMMAND_FLOATS:
                pos += 4  # not an opcode: resynchronise on the next float
                self.skipped_bytes += 4
                continue
            n = 4 * COMMAND_FLOATS[op]
            if len(buf) - pos < n:
                break
            out.append((op, struct.unpack_from(f"<{n // 4 - 1}f", buf, pos + 4)))
            pos += n
            if self.merge_reads:
                pos = len(buf)  # the original drops the rest of the read
        self._buf = buf[pos:]
        return out


def image_size(v: tuple[float, ...], max_side: int, max_bytes: int) -> tuple[int, int]:
    h, w = v
    if not all(math.isfinite(x) and x == int(x) for x in (h, w)):
        raise ProtocolError(f"image size must be whole numbers, got {h} x {w}")
    h, w = int(h), int(w)
    if not (1 <= h <= max_side and 1 <= w <= max_side):
        raise ProtocolError(f"image size {w} x {h} outside 1..{max_side} px")
    if h * w * 3 > max_bytes:
        raise ProtocolError(f"image of {h * w * 3} bytes exceeds the limit of {max_bytes}")
    return h, w
