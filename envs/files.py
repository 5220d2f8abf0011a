"""Writing files atomically: a temporary name beside the target, then a rename, so a reader
(or an interrupted run) never sees half a file. The one writer every layer uses."""

from __future__ import annotations

import os
from pathlib import Path


def atomic_write(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` (text as UTF-8) to ``path`` through ``.<name>.tmp`` and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())  # on disk before the rename: a power cut leaves old or new
    os.replace(tmp, path)
