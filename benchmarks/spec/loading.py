"""Config files: composed from YAML parts, overridden from the command line, validated.

A config file may list ``include:`` parts (paths relative to it); they are deep-merged in
order, then the file's own keys on top, then ``--set key.path=value`` overrides, each value
parsed as a YAML scalar (``yaml.safe_load``; nothing is ever evaluated). The result is
validated once; every error names the field (``env.pipe_diameter_mm: ...``). A config is
named by its file or, for one the package ships, by its name (``quick``: ``packaged.py``).
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml
from pydantic import BaseModel, ValidationError

from pipealign.benchmarks.spec.packaged import config_path


def first_error(where: str, exc: ValidationError) -> str:
    """The first of pydantic's errors as one line naming the field, prefixed by ``where``."""
    e = exc.errors()[0]
    loc = ".".join(map(str, e["loc"]))
    return f"{where}{'.' + loc if loc else ''}: {e['msg'].removeprefix('Value error, ')}"


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read(path: Path, seen: tuple = ()) -> dict:
    if path in seen:
        raise ValueError(f"{path}: include cycle")
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except OSError as exc:
        raise ValueError(f"{path}: cannot read config ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: a config must be a mapping")
    merged: dict = {}
    for inc in doc.pop("include", []) or []:
        merged = _merge(merged, _read((path.parent / inc).resolve(), (*seen, path)))
    return _merge(merged, doc)


def apply_set(doc: dict, assignment: str) -> dict:
    """Apply one ``key.path=value`` override; the value is parsed as a YAML scalar."""
    if "=" not in assignment:
        raise ValueError(f"--set {assignment!r}: expected key.path=value")
    key, raw = assignment.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ValueError(f"--set {assignment!r}: empty key")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ValueError(f"--set {assignment!r}: value is not valid YAML ({exc})") from None
    out = dict(doc)
    node = out
    for i, p in enumerate(parts[:-1]):
        if isinstance(node, list) and not (p.isdigit() and int(p) < len(node)):
            raise ValueError(f"--set {assignment!r}: {'.'.join(parts[:i + 1])} is not an "
                             f"index of a list of {len(node)}")
        child = node[int(p)] if isinstance(node, list) else (
            node.get(p) if isinstance(node, dict) else None)
        if isinstance(child, list):
            child = list(child)
        elif isinstance(child, dict):
            child = dict(child)
        else:
            child = {}
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise ValueError(f"--set {assignment!r}: {'.'.join(parts[:i + 1])} is not an "
                                 f"index of a list of {len(node)}")
            node[int(p)] = child
        else:
            node[p] = child
        node = child
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ValueError(f"--set {assignment!r}: {key} is not an index of a list of {len(node)}")
        node[int(last)] = value
    else:
        node[last] = value
    return out


def load_validated(model, path: str | Path, overrides: list[str] = (), resolve=None):
    """Read, compose, override (``resolve``: a last pass over the document) and validate a
    config file as ``model`` (ValueError naming the field). ``path`` is a file, else a packaged
    config's name (``quick``; :func:`~pipealign.benchmarks.spec.packaged.config_path`)."""
    path = config_path(path)
    doc = _read(path.resolve())
    for s in overrides:
        doc = apply_set(doc, s)
    if resolve is not None:
        doc = resolve(doc, path.resolve().parent)
    doc.setdefault("name", Path(path).stem)
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        lines = []
        for e in exc.errors():
            loc = ".".join(str(p) for p in e["loc"]) or "config"
            msg = e["msg"].removeprefix("Value error, ")
            if e["type"] == "extra_forbidden":
                allowed = _fields_at(model, e["loc"][:-1])
                if allowed:
                    msg = f"unknown key; allowed: {', '.join(allowed)}"
            # A model's own check names its field (a nested one, the dotted path) itself.
            located = re.match(r"[A-Za-z_]\w*(\.\w+)*: " if not e["loc"] else
                               r"[A-Za-z_]\w*(\.\w+)+: ", msg)
            lines.append(msg if located else f"{loc}: {msg}")
        if len(lines) == 1:  # one error: one line
            raise ValueError(f"{path}: {lines[0]}") from None
        raise ValueError(f"{path}: invalid config:\n  " + "\n  ".join(lines)) from None


def _fields_at(model, loc) -> list[str]:
    """The field names of the (nested) model that ``loc`` points into, for error messages."""
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return []
        ann = field.annotation
        candidates = [ann, *getattr(ann, "__args__", ())]
        nested = [c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)]
        if not nested:
            return []
        model = nested[0]
    return list(model.model_fields)
