"""Names to controllers: the registry's (``base.REGISTRY``, filled as each built-in module is
imported) and controllers from outside the package, named by a spec wherever a controller name
goes (a config's ``name``, ``--controller``, :func:`make_controller`):

* ``package.module:Class``: a class of an importable module;
* ``path/to/file.py:Class``: a class of a Python file (the path relative to the working
  directory, or absolute), imported under a module name made from its resolved path, so every
  process that resolves the spec imports the same module;
* ``name``: a controller an installed package declares in the entry-point group
  ``pipealign.controllers`` (``[project.entry-points."pipealign.controllers"]``).

Loading is lazy: importing pipealign imports no plugin; a spec is imported when it is first
resolved and registered under the spec itself, so a worker process resolves the same spec to
the same class. Loading is loud: a spec that does not import, or names no controller, raises
ValueError with one line naming the spec and the reason.

A class may subclass :class:`~pipealign.controllers.base.Controller` (the easy path), or be a
plain class with ``reset()`` and ``act(observation)`` (optionally a pydantic ``Config``, with
``Config.suggest(trial)`` to be tunable, and a ``name``): :func:`adapt` wraps it. Its
constructor takes ``(rig, config)``, ``(rig)``, ``(config)`` or nothing. A file's own imports
must be importable as they are (its folder is not added to ``sys.path``: a helper module beside
it belongs in a package), and a file plugin runs on the local backend (Ray's workers would not
know its module).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from pipealign.envs.rig import RigModel

from .base import REGISTRY, Controller, ControllerConfig

GROUP = "pipealign.controllers"
LOADED: set[str] = set()  # the specs this process loaded: a worker process loads them by spec


def is_spec(name: str) -> bool:
    """Whether ``name`` points outside the registry's built-ins (``module:Class``, ``file.py:Class``)."""
    return ":" in name


def installed_names() -> list[str]:
    """The controller names installed packages declare (entry points of :data:`GROUP`)."""
    return sorted(ep.name for ep in entry_points(group=GROUP))


def load_controller(spec: str) -> type[Controller]:
    """The controller class a spec names (the module's docstring), adapted if need be and
    registered under ``spec``. ValueError naming the spec and the reason."""
    if spec in REGISTRY:
        return REGISTRY[spec]
    if is_spec(spec):
        where, _, attr = spec.rpartition(":")
        if not where or not re.fullmatch(r"[A-Za-z_][\w.]*", attr):
            raise ValueError(f"controller {spec!r}: expected module:Class or path/to/file.py:Class")
        obj = getattr(_import(spec, where), attr.split(".")[0], None)
        for part in attr.split(".")[1:]:
            obj = getattr(obj, part, None)
        if obj is None:
            raise ValueError(f"controller {spec!r}: {where} has no {attr!r}")
    else:
        found = [ep for ep in entry_points(group=GROUP) if ep.name == spec]
        if not found:
            known = sorted({k for k in REGISTRY if not is_spec(k)} | set(installed_names()))
            raise ValueError(f"unknown {spec!r}; choose one of {', '.join(known)}; or "
                             "name one as package.module:Class or path/to/file.py:Class")
        try:
            obj = found[0].load()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - one line naming the spec (SystemExit too)
            raise ValueError(f"controller {spec!r}: its entry point {found[0].value!r} does not "
                             f"import ({type(exc).__name__}: {exc})") from None
    cls = adapt(obj, spec)
    REGISTRY[spec] = cls
    return cls


def _import(spec: str, where: str):
    if where.endswith(".py"):
        path = Path(where).resolve()
        if not path.is_file():
            raise ValueError(f"controller {spec!r}: no file {where}")
        stem, digest = re.sub(r"\W", "_", path.stem), hashlib.sha1(str(path).encode()).hexdigest()[:10]
        module = f"pipealign_plugin_{stem}_{digest}"
        if module in sys.modules:
            return sys.modules[module]
        loader = importlib.util.spec_from_file_location(module, path)
        mod = importlib.util.module_from_spec(loader)
        sys.modules[module] = mod  # before running it: its classes pickle by this name
        try:
            loader.loader.exec_module(mod)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - one line naming the spec (SystemExit too)
            del sys.modules[module]
            raise ValueError(f"controller {spec!r}: {where} does not import "
                             f"({type(exc).__name__}: {exc})") from None
        return mod
    try:
        return importlib.import_module(where)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - one line naming the spec (SystemExit too)
        raise ValueError(f"controller {spec!r}: module {where!r} does not import "
                         f"({type(exc).__name__}: {exc})") from None


def adapt(obj, spec: str) -> type[Controller]:
    """``obj`` as a :class:`Controller` subclass: itself if it is one, else an adapter around a
    plain class with ``reset()`` and ``act(observation)``. ValueError naming what is missing."""
    if not inspect.isclass(obj):
        raise ValueError(f"controller {spec!r}: {obj!r} is not a class")
    name = getattr(obj, "name", None if issubclass(obj, Controller) else obj.__name__)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][\w.-]*", name):
        raise ValueError(f"controller {spec!r}: {obj.__name__}.name must be a short name "
                         f"(letters, digits, _ . -), the label of its rows; got {name!r}")
    if issubclass(obj, Controller):
        if inspect.isabstract(obj):
            raise ValueError(f"controller {spec!r}: {obj.__name__} leaves abstract methods "
                             f"unimplemented ({', '.join(sorted(obj.__abstractmethods__))})")
        LOADED.add(spec)
        return obj
    missing = [m for m in ("reset", "act") if not callable(getattr(obj, m, None))]
    if missing:
        raise ValueError(f"controller {spec!r}: {obj.__name__} is no controller: it needs "
                         f"reset() and act(observation) (missing: {', '.join(missing)})")
    config = getattr(obj, "Config", None)
    if config is not None and not (inspect.isclass(config) and issubclass(config, ControllerConfig)):
        raise ValueError(f"controller {spec!r}: {obj.__name__}.Config must subclass "
                         "pipealign.controllers.ControllerConfig (a frozen pydantic model)")
    try:  # the constructor's signature, before any episode builds it
        constructor_arguments(obj, None, None)
    except TypeError as exc:
        raise ValueError(f"controller {spec!r}: {exc}") from None
    LOADED.add(spec)
    return type(f"Adapted{obj.__name__}", (Adapted,), {
        "name": name, "Config": config or ControllerConfig,
        "wrapped": obj, "__module__": __name__, "spec": spec})


class Adapted(Controller):
    """A plain class behind the :class:`Controller` protocol: built with what its constructor
    takes, ``reset`` and ``act`` passed through (``act`` timed and its command made finite by
    the base class). Pickled by its spec, so a worker process resolves it again."""

    wrapped: type
    spec: str

    def _reset(self) -> None:
        if not hasattr(self, "inner"):
            self.inner = self.wrapped(*constructor_arguments(self.wrapped, self.rig, self.config))
        self.inner.reset()

    def _act(self, observation: dict) -> np.ndarray:
        return self.inner.act(observation)

    def __reduce__(self):
        return (_rebuild, (self.spec, self.rig, self.config))


#: The constructors a plain class may have, as a TypeError names them.
SIGNATURES = "(rig, config), (rig), (config) or ()"


def constructor_arguments(cls: type, rig, config) -> tuple:
    """What a plain class's constructor takes, by its positional parameters' names: ``config``
    (or ``cfg``) alone gets the config, otherwise the first gets the rig and a second the
    config; keyword-only parameters keep their defaults. TypeError naming the constructor and
    the signatures accepted (:data:`SIGNATURES`) when it cannot be called so."""
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):  # a builtin's: it takes what it takes
        return (rig, config)
    names = [p.name for p in signature.parameters.values() if p.kind in kinds]
    args = (config,) if names and names[0] in ("config", "cfg") else (rig, config)[:min(len(names), 2)]
    try:
        signature.bind(*args)
    except TypeError as exc:
        raise TypeError(f"{cls.__name__}{signature}: {exc}; a controller's constructor takes "
                        f"{SIGNATURES} (other parameters need defaults)") from None
    return args


def source_digest(cls: type) -> str | None:
    """SHA-256 of the source a controller class comes from (its file, else its own source, as
    for a class defined in a notebook); None where neither can be read."""
    target = getattr(cls, "wrapped", cls)
    try:
        return hashlib.sha256(Path(inspect.getfile(target)).read_bytes()).hexdigest()
    except (TypeError, OSError):
        try:
            return hashlib.sha256(inspect.getsource(target).encode()).hexdigest()
        except (TypeError, OSError):
            return None


def _rebuild(spec: str, rig, config):
    return load_controller(spec)(rig, config)


def controller_class(name: str) -> type[Controller]:
    """The controller class of ``name``: a registered one, or a plugin's spec
    (``controllers/registry.py``); ValueError naming the spec and the reason."""
    return REGISTRY[name] if name in REGISTRY else load_controller(name)


def controller_config(name: str, config: ControllerConfig | dict | None = None) -> ControllerConfig:
    """``config`` validated as controller ``name``'s ``Config``; errors name the field."""
    cls = controller_class(name)
    if isinstance(config, cls.Config):
        return config
    try:
        return cls.Config(**(config or {}))
    except ValidationError as exc:
        raise ValueError("invalid controller config: " + "; ".join(
            _config_error(name, cls.Config, e) for e in exc.errors())) from None


def _config_error(name: str, model, e: dict) -> str:
    """One of pydantic's errors as ``name.field: what is wrong`` (an unknown key: the fields
    the config has)."""
    msg = e["msg"].removeprefix("Value error, ")
    if e["type"] == "extra_forbidden" and len(e["loc"]) == 1:
        msg = f"unknown key; allowed: {', '.join(model.model_fields) or 'none (it takes no config)'}"
    return f"{'.'.join([name, *map(str, e['loc'])])}: {msg}"


def make_controller(name: str, rig: RigModel, config: ControllerConfig | dict | None = None
                    ) -> Controller:
    """A registered controller by name; errors name the controller or the bad field."""
    return controller_class(name)(rig, controller_config(name, config))
