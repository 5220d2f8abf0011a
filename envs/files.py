"""Writing files atomically: a temporary name beside the target, then a rename, so a reader
(or an interrupted run) never sees half a file. The one writer every layer uses."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


def atomic_write(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` (text as UTF-8) to ``path`` through ``.<name>.<pid>.<random>.tmp`` and a
    rename: a name of its own, so two processes writing the same file never write into one
    temporary (the last rename wins, whole). An OSError names ``path`` (not the temporary
    file, which is removed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())  # on disk before the rename: a power cut leaves old or new
        os.replace(tmp, path)
    except OSError as exc:  # a full disk, a read-only folder: named by the file meant
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)  # half a file on a full disk is space taken
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc


def strict_json(doc, indent: int | None = 2, sort_keys: bool = False) -> str:
    """``doc`` as strict JSON text, NaN and infinities written as null (Python's ``json`` writes
    ``NaN``, which jq, browsers and most parsers refuse), with a final newline."""
    import json
    import math

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(doc), indent=indent, sort_keys=sort_keys, allow_nan=False) + "\n"
