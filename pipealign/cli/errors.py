"""The one line ``main`` prints for a failure the world caused rather than the input: a file
that cannot be written, a server that is not there, a Ctrl-C. Each names its cause and the
way out; the traceback stays behind ``PIPEALIGN_DEBUG=1``."""

from __future__ import annotations

import errno

#: What to do about the errors a file system raises most, by errno.
_FIXES = {
    errno.ENOSPC: "free space on that disk or write elsewhere (--out, --store)",
    errno.EDQUOT: "free space within your quota or write elsewhere (--out, --store)",
    errno.EACCES: "choose a folder you may write to (--out, --store)",
    errno.EPERM: "choose a folder you may write to (--out, --store)",
    errno.EROFS: "the file system is read-only: choose another folder (--out, --store)",
    errno.EEXIST: "a file stands where a folder is meant: remove it or choose another path",
    errno.ENOTDIR: "a file stands where a folder is meant: remove it or choose another path",
    errno.EISDIR: "a folder stands where a file is meant: choose a file's path",
    errno.ENOENT: "check the path",
    errno.ENAMETOOLONG: "choose a shorter path",
    errno.EMFILE: "raise the limit of open files (ulimit -n) or use fewer workers",
}


def _store_note(args) -> str:
    """For a run that stores episodes as they finish: none of them is lost."""
    if getattr(args, "verb", None) == "bench" and getattr(args, "store", None):
        return f"; the finished episodes are kept in {args.store}: rerun the same command to resume"
    return ""


def usage(exc: ValueError) -> str:
    """Bad input's line (exit 2): the error's own message; a pydantic ``ValidationError`` that
    reached ``main`` unworded gives its first error as ``field.path: what is wrong``, never
    pydantic's dump with its input and URL."""
    errors = getattr(exc, "errors", None)
    if type(exc).__name__ == "ValidationError" and callable(errors) and errors():
        found = errors()
        loc = ".".join(map(str, found[0]["loc"]))
        msg = found[0]["msg"].removeprefix("Value error, ")
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        return f"{loc}: {msg}{more}" if loc else f"{msg}{more}"
    return str(exc) or type(exc).__name__


def os_error(args, exc: OSError) -> str:
    """``PATH: reason (ECODE): what to do`` for an OSError (a write refused, a disk full)."""
    path = exc.filename if exc.filename is not None else "a file"
    if exc.filename2 is not None:
        path = f"{path} -> {exc.filename2}"
    reason = exc.strerror or str(exc) or type(exc).__name__
    code = errno.errorcode.get(exc.errno) if exc.errno is not None else None
    fix = _FIXES.get(exc.errno, "")
    return (f"{path}: {reason}{f' ({code})' if code else ''}"
            f"{f': {fix}' if fix else ''}{_store_note(args)}")


def connection(args, exc: ConnectionError) -> str:
    """A server that is not there or went away. A client's own message names its address
    already (``SeedClient``); a bare socket error gets the verb's ``--host``/``--port``."""
    if exc.errno is None:  # worded by the client: its address and what to start
        return str(exc) or type(exc).__name__
    host, port = getattr(args, "host", None), getattr(args, "port", None)
    where = f"{host}:{port}" if host is not None and port is not None else "the server"
    reason = (exc.strerror or str(exc)).lower()
    return f"cannot connect to {where} ({reason}): start pipealign serve first"


def interrupted(args) -> str:
    """The line of a Ctrl-C. For ``bench``: how many of its config's episodes the store holds
    (each is stored as it finishes) and that the same command resumes."""
    if getattr(args, "verb", None) != "bench" or not getattr(args, "store", None):
        return "interrupted"
    try:
        n = stored_episodes(args.config, list(args.set or []), args.store)
    except (ValueError, OSError):  # the config never loaded: nothing ran
        return "interrupted"
    return (f"interrupted: {n} episodes are stored in {args.store}; "
            "rerun the same command to resume")


def stored_episodes(config: str, overrides: list[str], store: str) -> int:
    """How many episodes of the config ``config`` (with ``overrides``) ``store`` holds."""
    from pathlib import Path

    from pipealign.benchmarks.running.runner import tasks
    from pipealign.benchmarks.running.store import episode_path, is_stored
    from pipealign.benchmarks.spec.config import load_bench_config

    cfg = load_bench_config(config, overrides)
    return sum(is_stored(episode_path(Path(store), cfg.config_hash, t.key)) for t in tasks(cfg))
