"""pipealign: a benchmark suite for vision-based alignment of large pipes.

The public API, re-exported from the package's layers (``pipealign.envs``,
``pipealign.controllers``, ``pipealign.benchmarks``).
"""

import gymnasium

from pipealign.envs import (
    LaserPlane,
    Measurement,
    OcamCamera,
    PerceptionOptions,
    Pipe,
    RenderOptions,
    RingSensor,
    Scene,
    SensorGeometry,
    measure,
    render_frame,
)

__version__ = "0.1.0"

if "PipeAlign-v0" not in gymnasium.registry:
    gymnasium.register(id="PipeAlign-v0", entry_point="pipealign.envs.pipe_align_env:PipeAlignEnv")

__all__ = ["OcamCamera", "Pipe", "LaserPlane", "Scene", "SensorGeometry", "RenderOptions",
           "render_frame", "Measurement", "PerceptionOptions", "RingSensor", "measure"]
