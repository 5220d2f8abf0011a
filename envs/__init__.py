"""The simulated plant and its sensor: camera model, scene geometry, renderer, perception."""

from .camera import OcamCamera
from .geometry import LaserPlane, Pipe, Scene, SensorGeometry
from .perception import Measurement, PerceptionOptions, RingSensor, measure
from .render import RenderOptions, render_frame

__all__ = ["OcamCamera", "Pipe", "LaserPlane", "Scene", "SensorGeometry", "RenderOptions",
           "render_frame", "Measurement", "PerceptionOptions", "RingSensor", "measure"]
