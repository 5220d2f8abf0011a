"""pipealign: a benchmark suite for vision-based alignment of large pipes.

The public API, re-exported from the package's layers (``pipealign.envs``,
``pipealign.controllers``, ``pipealign.benchmarks``) and loaded on first use; importing
``pipealign`` registers ``PipeAlign-v0`` with gymnasium.
"""

import importlib

import gymnasium

__version__ = "0.2.0"  # the one place the version is written (pyproject.toml reads it)

_PUBLIC = {
    "OcamCamera": "pipealign.envs.sensing.camera",
    "LaserPlane": "pipealign.envs.sensing.geometry",
    "SensorGeometry": "pipealign.envs.sensing.geometry",
    "Measurement": "pipealign.envs.sensing.perception",
    "PerceptionOptions": "pipealign.envs.sensing.perception",
    "RingSensor": "pipealign.envs.sensing.perception",
    "measure": "pipealign.envs.sensing.perception",
    "Pipe": "pipealign.envs.world.scene",
    "Scene": "pipealign.envs.world.scene",
    "RenderOptions": "pipealign.envs.world.render",
    "render_frame": "pipealign.envs.world.render",
    "PipeAlignEnv": "pipealign.envs.pipe_align_env",
    "EnvConfig": "pipealign.envs.config",
    "RigModel": "pipealign.envs.rig",
    "make_controller": "pipealign.controllers.registry",
    "BenchConfig": "pipealign.benchmarks.spec.config",
    "load_bench_config": "pipealign.benchmarks.spec.config",
    "load_train_config": "pipealign.benchmarks.spec.train_config",
    "evaluate": "pipealign.benchmarks.jobs.evaluate",
}

if "PipeAlign-v0" not in gymnasium.registry:
    gymnasium.register(id="PipeAlign-v0", entry_point="pipealign.envs.pipe_align_env:PipeAlignEnv",
                       vector_entry_point="pipealign.envs.vector_env:PipeAlignVectorEnv")

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'pipealign' has no attribute {name!r}")
    value = getattr(importlib.import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value
