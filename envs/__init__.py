"""The world and its sensor: ``sensing/`` (what works on real photographs: camera model,
perception, calibration), ``world/`` (the simulated truth: scene, renderer, lunette, scenarios),
``seed_protocol/`` (the authors' simulator protocol), ``rig`` (what a controller may know) and
the gymnasium glue (``pipe_align_env``, ``config``, ``sensors``). ``docs/design.md`` draws it.

The public names load on first use, so importing one room does not load the others.
"""

from __future__ import annotations

import importlib

_PUBLIC = {
    "OcamCamera": "sensing.camera", "LaserPlane": "sensing.geometry",
    "SensorGeometry": "sensing.geometry", "Measurement": "sensing.perception",
    "PerceptionOptions": "sensing.perception", "RingSensor": "sensing.perception",
    "measure": "sensing.perception", "Pipe": "world.scene", "Scene": "world.scene",
    "RenderOptions": "world.render", "render_frame": "world.render",
    "RigModel": "rig", "EnvConfig": "config", "PipeAlignEnv": "pipe_align_env",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(f"{__name__}.{_PUBLIC[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

