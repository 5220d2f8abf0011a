"""Where a job writes, checked before its first episode: a folder or file that cannot be
written, a committed results folder, or a folder holding another run's results is refused with
one line naming the path, the cause and what to do, so a run never ends in an error after its
episodes, nor over results it was not asked to replace.

The rules (docs/benchmarks.md, "Where a run writes"):

* ``results/`` of the repository (the folder beside ``results/manifest.yaml``, found beside the
  installed package or in the working folder) holds committed outputs. ``bench`` may write
  only ``results/<its config's name>`` there (what ``pipealign reproduce`` regenerates), and
  ``evaluate`` nothing.
* A folder that holds a ``run.json`` is a results folder: ``bench`` replaces it only with
  the same config's results (by name: a changed config under the same name is a rerun),
  ``evaluate`` only with an earlier evaluation of the same entry on the same suite config.
* A folder that holds files but no ``run.json`` is nobody's results folder: refused.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]


def check_folder(path: str | Path, flag: str) -> Path:
    """``path`` when a folder there can be written (it exists, or can be created); ValueError
    naming it and the cause otherwise. Proven by creating and removing a file in the folder or
    in its nearest existing parent, so nothing is created."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: a file, not a folder: name a folder")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{flag} {path}: cannot be created, {probe} is a file: name another folder")
    try:
        fd, name = tempfile.mkstemp(dir=probe, prefix=".pipealign-probe-")
    except OSError as exc:
        where = "cannot write in it" if probe == path else f"cannot be created in {probe}"
        raise ValueError(f"{flag} {path}: {where} ({exc.strerror}): name a writable folder") from None
    os.close(fd)
    os.unlink(name)
    return path


def check_file(path: str | Path, flag: str) -> Path:
    """``path`` when a file can be written there atomically (a temporary file in its folder,
    then a rename); ValueError naming it and the cause otherwise."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path}: a folder, not a file: name a file")
    check_folder(path.parent, f"{flag} {path}: its folder")
    return path


def check_new_file(path: str | Path, flag: str) -> Path:
    """``path`` when a file of one's own can be written there: :func:`check_file`, and not
    inside the committed results (a table there is a committed output)."""
    path = check_file(path, flag)
    for root in committed_roots():
        if _inside(path.resolve(), root):
            raise ValueError(f"{flag} {path}: inside {root}, which holds committed outputs: "
                             "name a file outside it, e.g. under runs/")
    return path


def committed_roots() -> list[Path]:
    """The repository's ``results/`` folders (resolved): beside the installed package and in
    the working folder, wherever ``results/manifest.yaml`` marks committed outputs."""
    roots = [(where / "results").resolve() for where in (PACKAGE_ROOT, Path.cwd())]
    return list(dict.fromkeys(r for r in roots if (r / "manifest.yaml").is_file()))


def is_committed(path: str | Path) -> bool:
    """Whether ``path`` lies in (or is) the repository's committed ``results/``."""
    here = Path(path).resolve()
    return any(_inside(here, root) for root in committed_roots())


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def _record(out: Path, flag: str) -> dict | None:
    """The ``run.json`` in ``out`` (None when there is none); ValueError when ``out`` holds
    files but no readable run.json: nobody's results folder, never written over."""
    path = out / "run.json"
    if not path.is_file():
        if out.is_dir() and any(out.iterdir()):
            raise ValueError(f"{flag} {out}: holds files but no run.json (not a results folder): "
                             "name a new or empty folder")
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{flag} {out}: its run.json cannot be read ({exc}): name a new or "
                         "empty folder") from None
    if not isinstance(record, dict):
        raise ValueError(f"{flag} {out}: its run.json is not pipealign's: name a new or empty folder")
    return record


def _config_name(record: dict) -> str | None:
    config = record.get("config")
    return config.get("name") if isinstance(config, dict) else None


def check_bench_out(out: str | Path, name: str, flag: str = "--out") -> Path:
    """``out`` when ``bench`` (or ``report``) may write config ``name``'s results folder there:
    writable, not a committed folder but ``results/<name>``, not another config's or an
    entry's results folder. ValueError saying why and what to do otherwise."""
    out = check_folder(out, flag)
    here = out.resolve()
    for root in committed_roots():
        if _inside(here, root) and here != root / name:
            raise ValueError(f"{flag} {out}: inside {root}, which holds committed outputs (only "
                             f"{root / name} is this config's, which pipealign reproduce "
                             f"regenerates): leave --out out to write runs/{name}/")
    record = _record(out, flag)
    if record is None:
        return out
    entry = record.get("entry")
    if isinstance(entry, dict):
        raise ValueError(f"{flag} {out}: holds pipealign evaluate's entry "
                         f"{entry.get('label')!r}, not {name!r}'s results: name another folder "
                         f"(default runs/{name}/)")
    other = _config_name(record)
    if other != name:
        raise ValueError(f"{flag} {out}: holds the results of config {other!r}, not {name!r}: "
                         f"name another folder (default runs/{name}/)")
    return out


def check_entry_out(out: str | Path, label: str, suite_hash: str, results: str | Path) -> Path:
    """``out`` when ``evaluate`` may write entry ``label``'s folder there: writable, outside
    the committed results and the suite's results folder, and empty, new or an earlier
    evaluation of the same entry on the same suite config. ValueError saying why otherwise."""
    out = check_folder(out, "--out")
    here, suite = out.resolve(), Path(results).resolve()
    if _inside(here, suite) or _inside(suite, here):
        raise ValueError(f"--out {out}: the suite's results folder {results} (or a folder "
                         f"holding it), which the entry is ranked against: name a folder of its "
                         f"own, e.g. runs/{label}")
    for root in committed_roots():
        if _inside(here, root):
            raise ValueError(f"--out {out}: inside {root}, which holds committed outputs: name a "
                             f"folder outside it, e.g. runs/{label}")
    record = _record(out, "--out")
    if record is None:
        return out
    entry = record.get("entry") if isinstance(record.get("entry"), dict) else {}
    suite_of = entry.get("suite") if isinstance(entry.get("suite"), dict) else {}
    if entry.get("label") != label or suite_of.get("config_hash") != suite_hash:
        what = (f"the evaluation of {entry.get('label')!r} on suite config "
                f"{suite_of.get('config_hash')}" if entry else
                f"the results of config {_config_name(record)!r}")
        raise ValueError(f"--out {out}: holds {what}, not an earlier evaluation of {label!r} on "
                         f"this suite (config {suite_hash}): name another folder, e.g. runs/{label}")
    return out
