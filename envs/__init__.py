"""The world and its sensor: ``sensing/`` (what works on real photographs: camera model,
perception, calibration), ``world/`` (the simulated truth: scene, renderer, lunette, scenarios),
``seed_protocol/`` (the authors' simulator protocol), ``rig`` (what a controller may know) and
the gymnasium glue (``pipe_align_env``, ``config``, ``sensors``). ``docs/design.md`` draws it.

The public names load on first use, so importing one room does not load the others; the
modules' old flat paths (``pipealign.envs.camera``, ``pipealign.envs.render``, ...) still
import, as aliases of their new homes (deprecated).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types
import warnings

_PUBLIC = {
    "OcamCamera": "sensing.camera", "LaserPlane": "sensing.geometry",
    "SensorGeometry": "sensing.geometry", "Measurement": "sensing.perception",
    "PerceptionOptions": "sensing.perception", "RingSensor": "sensing.perception",
    "measure": "sensing.perception", "Pipe": "world.scene", "Scene": "world.scene",
    "RenderOptions": "world.render", "render_frame": "world.render",
    "RigModel": "rig", "EnvConfig": "config", "PipeAlignEnv": "pipe_align_env",
}

#: Where each module of the old flat ``envs/`` lives now.
MOVED = {
    "camera": "sensing.camera", "lens_kernels": "sensing.lens_kernels",
    "geometry": "sensing.geometry", "perception": "sensing.perception",
    "radial_scan": "sensing.radial_scan", "circlefit": "sensing.circlefit",
    "imageio": "sensing.imageio", "calibration": "sensing.calibration",
    "render": "world.render", "raster": "world.raster", "target": "world.target",
    "lunette": "world.lunette", "scenario": "world.scenario", "fast_sensor": "world.fast_sensor",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(f"{__name__}.{_PUBLIC[name]}"), name)
        globals()[name] = value
        return value
    if name in MOVED:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``pipealign.envs.<old>`` imports as the module it moved to (the same module object)."""

    def find_spec(self, fullname, path=None, target=None):
        head, _, tail = fullname.rpartition(".")
        if head != __name__ or tail not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        tail = spec.name.rpartition(".")[2]
        warnings.warn(f"{spec.name} moved to {__name__}.{MOVED[tail]}", DeprecationWarning,
                      stacklevel=3)
        module = importlib.import_module(f"{__name__}.{MOVED[tail]}")
        if tail != "geometry":
            return module
        # The old geometry held the pipe and the scene too; they now live in world.scene.
        old = types.ModuleType(spec.name, module.__doc__)
        old.__dict__.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
        scene = importlib.import_module(f"{__name__}.world.scene")
        old.Pipe, old.Scene = scene.Pipe, scene.Scene
        return old

    def exec_module(self, module):
        pass  # the module it aliases is already executed


if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
    sys.meta_path.append(_MovedModules())
