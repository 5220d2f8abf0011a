"""The episode store: one file per finished episode, under
``<store>/episodes/<config hash>/<variant>/<controller>[/seed<N>]/<scenario>.npz`` (a failure:
``.failed.json`` with its traceback). Every file is written atomically (a temporary name, then a
rename), so a killed run leaves nothing half-written and a rerun resumes from what is there.

A stored episode is reused only when it is what the run asks for, made by the code that would
make it now. Each file carries its own key (``EpisodeKey``: config hash, variant, controller,
scenario, training seed, and the code key of ``code_key.py``) and a SHA-256 of its contents.
On read (``read_stored``):

* *ok*: the key and the checksum match: reused (the key names the task's content too: a change
  in how the config's scenarios, env or controller config are built reruns it);
* *stale*: a valid file made by other code (another code key, or a file from before episodes
  carried their key): rerun, the new episode replaces it;
* *corrupt*: unreadable, truncated, its checksum wrong, or another episode's file (another
  scenario, controller, seed or config): moved aside to ``<store>/corrupt/`` and rerun, with one
  line saying so;
* *failed*: a stored failure, reused (a failure is a result) unless the run retries failures
  (``--retry-failed``) or the failure was environmental (``episode.ENVIRONMENTAL`` raised outside
  the controller's calls: a connection refused or reset, a timeout: the ``unity`` server was
  down), which is retried on every run;
* *unkeyed*: a file from before episodes carried their key: rerun like a stale one, and never
  read by a report (nothing in it says whose episode it is).

Episodes are read with ``allow_pickle=False``: a store holds data, never code.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pipealign.envs.files import atomic_write


@dataclass(frozen=True)
class EpisodeKey:
    """What a stored episode is: the config hash, its task's key and the code key that made it."""

    config_hash: str
    variant: str
    controller: str
    scenario: str
    seed: int
    code: str
    task: str = ""  # the digest of the task's content (scenario, env, controller config)


@dataclass
class Stored:
    """What the store holds for one key: ``status`` is missing, ok, stale, corrupt or failed."""

    status: str
    episode: dict | None = None
    reason: str = ""


class StoreError(ValueError):
    """A stored file that cannot be used, named with why."""


def episode_path(out: Path, cfg_hash: str, key: tuple[str, str, str, int]) -> Path:
    """The file of task ``key`` (without its suffix); ValueError if a name would leave the store."""
    for part in (cfg_hash, *key[:3]):
        if not isinstance(part, str) or not part or part in (".", "..") or "/" in part \
                or "\\" in part or "\0" in part:
            raise ValueError(f"episode store: {part!r} cannot name a folder of the store (a label "
                             "is letters, digits and _ . + -)")
    folder = Path(out) / "episodes" / cfg_hash / key[0] / key[1]
    return (folder / f"seed{key[3]}" if key[3] else folder) / key[2]


def _checksum(arrays: dict, failure: str, flags: list, meta: dict) -> str:
    h = hashlib.sha256(json.dumps([failure, flags, meta], sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name} {a.dtype.str} {a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _failure_checksum(traceback: str, meta: dict, environmental: bool) -> str:
    return hashlib.sha256(json.dumps([traceback, meta, environmental], sort_keys=True)
                          .encode()).hexdigest()


def store_episode(path: Path, result: dict, key: EpisodeKey | None = None) -> None:
    """Store one episode's result under ``path`` (its suffix added), with ``key`` inside."""
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = asdict(key) if key is not None else {}
    if result["ok"]:
        arrays = {k: np.asarray(v) for k, v in result["arrays"].items()}
        digest = _checksum(arrays, result["failure"], result["flags"], meta)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays, failure=np.asarray(result["failure"]),
                            flags=np.asarray(json.dumps(result["flags"])),
                            meta=np.asarray(json.dumps({"key": meta, "sha256": digest})))
        atomic_write(path.with_suffix(".npz"), buf.getvalue())
        _remove(path.with_suffix(".failed.json"))  # a retried failure that now ran
    else:
        env = bool(result.get("environmental", False))  # run_episode tells (episode.py)
        doc = {"traceback": result["traceback"], "environmental": env, "key": meta,
               "sha256": _failure_checksum(result["traceback"], meta, env)}
        atomic_write(path.with_suffix(".failed.json"), json.dumps(doc))
        _remove(path.with_suffix(".npz"))


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


def _read_npz(path: Path) -> tuple[dict, dict]:
    """The episode in ``path`` and its meta ({} for a file from before episodes had one);
    StoreError naming what is wrong."""
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if not {"failure", "flags"} <= files:
                raise StoreError("not an episode file (no failure and flags)")
            arrays = {k: z[k] for k in z.files if k not in ("failure", "flags", "meta")}
            episode = {"ok": True, "arrays": arrays, "failure": str(z["failure"]),
                       "flags": json.loads(str(z["flags"]))}
            meta = json.loads(str(z["meta"])) if "meta" in files else {}
    except StoreError:
        raise
    except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, zlib.error, ...: any damage
        raise StoreError(f"unreadable ({type(exc).__name__}: {exc})") from None
    if meta and meta.get("sha256") != _checksum(arrays, episode["failure"], episode["flags"],
                                                meta.get("key", {})):
        raise StoreError("its contents do not match their checksum")
    return episode, meta


def _read_failed(path: Path) -> tuple[dict, dict, bool]:
    try:
        doc = json.loads(path.read_text())
        traceback = doc["traceback"]
        if not isinstance(traceback, str):
            raise TypeError("traceback is no text")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise StoreError(f"unreadable ({type(exc).__name__}: {exc})") from None
    meta = {"key": doc.get("key"), "sha256": doc.get("sha256")} if "key" in doc else {}
    env = bool(doc.get("environmental", False))
    if meta and meta["sha256"] != _failure_checksum(traceback, meta["key"], env):
        raise StoreError("its contents do not match their checksum")
    return {"ok": False, "traceback": traceback}, meta, env


_IDENTITY = ("config_hash", "variant", "controller", "scenario", "seed")


def _mismatch(meta: dict, key: EpisodeKey) -> tuple[str, str] | None:
    """("corrupt" | "stale" | "unkeyed", why) when the file's own key is not ``key``."""
    if not meta:
        return "unkeyed", "made before episodes carried their key"
    mine, want = meta.get("key") or {}, asdict(key)
    other = [f for f in _IDENTITY if mine.get(f) != want[f]]
    if other:
        return "corrupt", ("it holds another episode (" + ", ".join(
            f"{f} {mine.get(f)!r}, not {want[f]!r}" for f in other) + ")")
    if mine.get("code") != key.code:
        return "stale", f"made by other code (code key {mine.get('code')}, now {key.code})"
    if mine.get("task") != key.task:
        return "stale", "made for another task content (the scenario, env or controller config " \
                        "this code builds from the config changed)"
    return None


def read_stored(path: Path, key: EpisodeKey, retry_failed: bool = False) -> Stored:
    """What the store holds for ``key`` at ``path`` (see the module's docstring); never raises
    for a damaged file: it is reported as corrupt."""
    npz, failed = path.with_suffix(".npz"), path.with_suffix(".failed.json")
    try:
        if npz.exists():
            episode, meta = _read_npz(npz)
            env = False
        elif failed.exists():
            episode, meta, env = _read_failed(failed)
        else:
            return Stored("missing")
    except StoreError as exc:
        return Stored("corrupt", reason=str(exc))
    wrong = _mismatch(meta, key)
    if wrong is not None:  # a stale episode is valid data: a report may still read it
        return Stored(wrong[0], episode if wrong[0] == "stale" else None, wrong[1])
    if not episode["ok"] and (retry_failed or env):
        return Stored("failed", episode, "environmental failure: retried" if env
                      else "a failure, retried on request (--retry-failed)")
    return Stored("ok", episode)


def peek_stored(path: Path, key: EpisodeKey, retry_failed: bool = False) -> str:
    """``read_stored``'s status alone (what a dry run counts)."""
    return read_stored(path, key, retry_failed).status


def move_aside(store: Path, path: Path) -> list[Path]:
    """Move the files of a corrupt episode to ``<store>/corrupt/`` (same relative path, a
    number added where one is there already), so a rerun replaces them and nothing is lost."""
    moved = []
    for f in (path.with_suffix(".npz"), path.with_suffix(".failed.json")):
        if not f.exists():
            continue
        try:
            rel = f.resolve().relative_to(Path(store).resolve())
        except ValueError:
            rel = Path(f.name)
        dest = Path(store) / "corrupt" / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        n = 1
        while dest.exists():
            dest = dest.with_name(f"{f.name}.{n}")
            n += 1
        os.replace(f, dest)
        moved.append(dest)
    return moved


def load_episode(path: Path) -> dict:
    """A stored episode: ``{"ok": True, "arrays": ..., "failure": ...}`` or the failure;
    StoreError naming the file when it cannot be read or fails its checksum."""
    try:
        if path.with_suffix(".npz").exists():
            return _read_npz(path.with_suffix(".npz"))[0]
        return _read_failed(path.with_suffix(".failed.json"))[0]
    except StoreError as exc:
        raise StoreError(f"{path}: {exc}") from None


def is_stored(path: Path) -> bool:
    return path.with_suffix(".npz").exists() or path.with_suffix(".failed.json").exists()


def clear_partial_writes(out: Path, cfg_hash: str) -> None:
    """Remove the temporary files a killed run never finished (their episodes rerun)."""
    for stale in (Path(out) / "episodes" / cfg_hash).rglob(".*.tmp"):
        stale.unlink()
