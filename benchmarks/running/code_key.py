"""What made an episode: the digest of the code (and data files) that an episode of a controller
runs, the part of the episode store's key that the config hash cannot see.

A stored episode is reused only if the code that made it is unchanged. The config hash pins
what a run *asks for*; this digest pins what *answers*: pipealign's version, the episode's own
module (``episode.py``), every source file of the world, its sensor and the env
(``pipealign.envs``, whole: a change anywhere in the world reruns every episode), and the
controller's module with the pipealign modules (and, for a plugin, the modules of its own
package) it imports, followed through their imports (``registry.py`` and ``base.py`` among
them), plus the data files the controller declares
(``Controller.episode_inputs``: a learned entry's model and its normalisation). A plugin's own
file enters through the same closure. Third-party libraries (numpy, OpenCV, torch) are not in
it: another library version is another machine, whose results agree within the tolerances of
``analysis/tolerances.py``, not bit for bit.

The closure is read from the sources' import statements (``ast``), not from ``sys.modules``: a
controller's episodes do not depend on another controller that happens to be imported, so a
changed MPC reruns MPC's episodes and no other's.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
from functools import cache, lru_cache
from pathlib import Path

import pipealign

_EPISODE_MODULE = "pipealign.benchmarks.running.episode"
_ALWAYS = ("pipealign.controllers.registry", "pipealign.controllers.base")


@cache
def _module_file(name: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError, AttributeError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


@cache  # each file parsed once a process, whatever the roots that reach it
def _imports(name: str, path: Path, packages: tuple[str, ...]) -> set[str]:
    """The modules of ``packages`` that module ``name`` (file ``path``) names in its imports,
    function bodies included (lazy imports run in episodes too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _statements(ast.parse(path.read_bytes(), filename=str(path)).body):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            if target.split(".")[0] not in packages:  # another's (scipy): never looked up, which
                continue                                # would import it (find_spec imports parents)
            subs = {f"{target}.{a.name}" for a in node.names}
            subs = {m for m in subs if _module_file(m) is not None}  # `from pkg import module`
            found.update(subs)
            if node.module or len(subs) < len(node.names):  # names of the package itself
                found.add(target)
    return {m for m in found if m.split(".")[0] in packages and _module_file(m) is not None}


def _statements(body: list):
    """Every statement in ``body`` and the blocks inside it (function bodies, branches, handlers):
    imports are statements, so the expressions, nine nodes in ten, are never visited."""
    for node in body:
        yield node
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            inner = getattr(node, field, None)
            if isinstance(inner, list):
                yield from _statements(inner)


@cache
def _closure(root: str) -> frozenset[tuple[str, Path]]:
    """``(module, file)`` of ``root`` and every module of pipealign, or of ``root``'s own
    top-level package (a plugin's helpers), reachable through its imports."""
    packages = tuple(dict.fromkeys(("pipealign", root.split(".")[0])))
    seen: dict[str, Path] = {}
    todo = [root]
    while todo:
        name = todo.pop()
        path = _module_file(name)
        if name in seen or path is None:
            continue
        seen[name] = path
        # The world's files are all in the key already: no need to read their imports.
        if not name.startswith("pipealign.envs"):
            todo.extend(_imports(name, path, packages) - seen.keys())
    return frozenset(seen.items())


@cache
def _world_files() -> frozenset[tuple[str, Path]]:
    folder = _module_file("pipealign.envs").parent
    return frozenset((".".join(("pipealign", "envs", *p.relative_to(folder).with_suffix("").parts)), p)
                     for p in folder.rglob("*.py"))


def episode_code_files(cls: type) -> dict[str, Path]:
    """Every source an episode of controller class ``cls`` runs, by module name (see the
    module's docstring); a file plugin (``path.py:Class``) by its file's name."""
    target = getattr(cls, "wrapped", cls)  # a plain class adapted: the user's own code
    files = dict(_world_files())
    files[_EPISODE_MODULE] = _module_file(_EPISODE_MODULE)  # itself only: it imports every law
    for root in (*_ALWAYS, target.__module__):
        files.update(_closure(root))
    own = _source_file(target)
    if own is not None and own not in files.values():
        files[target.__module__] = own
    # A file plugin's module name is made from its resolved path: name it by its file alone.
    return {(Path(p).name if m.startswith("pipealign_plugin_") else m): p
            for m, p in sorted(files.items())}


def _source_file(cls: type) -> Path | None:
    try:
        return Path(inspect.getfile(cls)).resolve()
    except (TypeError, OSError):
        return None


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@lru_cache(maxsize=256)
def _code_digest(cls: type) -> str:
    h = hashlib.sha256(f"pipealign {pipealign.__version__}\n".encode())
    for name, path in episode_code_files(cls).items():
        h.update(f"{name} {_file_digest(path)}\n".encode())
    wrapped = getattr(cls, "wrapped", None)
    if wrapped is not None and _source_file(wrapped) is None:
        try:  # a class defined in a notebook: its own source
            h.update(inspect.getsource(wrapped).encode())
        except (TypeError, OSError):
            pass
    return h.hexdigest()


def forget() -> None:
    """Drop the cached digests (for a process that edits sources and runs again: tests)."""
    for cached in (_closure, _imports, _world_files, _code_digest, _module_file):
        cached.cache_clear()


def episode_code_key(cls: type, config=None) -> str:
    """The digest of what an episode of ``cls`` with its typed ``config`` runs: the code (above)
    and the data files the controller declares for that config (``episode_inputs``)."""
    h = hashlib.sha256(_code_digest(cls).encode())
    inputs = getattr(cls, "episode_inputs", None)
    for path in (inputs(config) if inputs is not None and config is not None else []):
        h.update(f"{Path(path).name} {_file_digest(Path(path))}\n".encode())
    return h.hexdigest()[:16]
