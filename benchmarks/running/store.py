"""The episode store: one file per finished episode, under
``<store>/episodes/<config hash>/<variant>/<controller>[/seed<N>]/<scenario>.npz`` (a failure:
``.failed.json`` with its traceback). Every file is written atomically (a temporary name, then a
rename), so a killed run leaves nothing half-written and a rerun resumes from what is there."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from pipealign.envs.files import atomic_write


def episode_path(out: Path, cfg_hash: str, key: tuple[str, str, str, int]) -> Path:
    folder = out / "episodes" / cfg_hash / key[0] / key[1]
    return (folder / f"seed{key[3]}" if key[3] else folder) / key[2]


def store_episode(path: Path, result: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if result["ok"]:
        buf = io.BytesIO()
        np.savez_compressed(buf, **result["arrays"], failure=np.asarray(result["failure"]),
                            flags=np.asarray(json.dumps(result["flags"])))
        atomic_write(path.with_suffix(".npz"), buf.getvalue())
    else:
        atomic_write(path.with_suffix(".failed.json"), json.dumps({"traceback": result["traceback"]}))


def load_episode(path: Path) -> dict:
    """A stored episode: ``{"ok": True, "arrays": ..., "failure": ...}`` or the failure."""
    if path.with_suffix(".npz").exists():
        with np.load(path.with_suffix(".npz")) as z:
            arrays = {k: z[k] for k in z.files if k not in ("failure", "flags")}
            return {"ok": True, "arrays": arrays, "failure": str(z["failure"]),
                    "flags": json.loads(str(z["flags"]))}
    doc = json.loads(path.with_suffix(".failed.json").read_text())
    return {"ok": False, "traceback": doc["traceback"]}


def is_stored(path: Path) -> bool:
    return path.with_suffix(".npz").exists() or path.with_suffix(".failed.json").exists()


def clear_partial_writes(out: Path, cfg_hash: str) -> None:
    """Remove the temporary files a killed run never finished (their episodes rerun)."""
    for stale in (Path(out) / "episodes" / cfg_hash).rglob(".*.tmp"):
        stale.unlink()
