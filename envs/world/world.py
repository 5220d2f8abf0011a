"""The world: the truth of an episode, stepped one control period at a time.

A :class:`World` holds what no controller may see: the lunette as it really is, the scenario's
disturbances and faults, the rig's true geometry (the scenario's misalignment of camera and
laser) and the lens that really renders the frames (the scenario's truth lens).
``reset(scenario)`` and ``step(command)`` return a :class:`WorldState`, the truth at that step,
fixed for every use within it (sensing, failure checks, ``info``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rig import LunetteConfig
from ..sensing.camera import OcamCamera
from ..sensing.geometry import LaserPlane, SensorGeometry
from .lens import truth_camera
from .lunette import Lunette
from .scenario import ActuatorStall, Occlusion, Scenario
from .scene import Pipe, Scene


@dataclass(frozen=True)
class WorldState:
    """The truth at one step: the pipe's centre (x right, y up, mm, at the measured section),
    the disturbance in it, the lunette's output, the faults active over the step."""

    step: int
    t_s: float
    centre_mm: np.ndarray
    disturbance_mm: np.ndarray
    lunette_mm: np.ndarray
    faults: list
    scenario: Scenario
    truth: SensorGeometry
    pipe_diameter_mm: float
    camera: OcamCamera  # the lens that renders this step's frame (the scenario's truth lens)

    def scene(self) -> Scene:
        """The true scene a frame of this step shows (occluded arcs included)."""
        arcs = tuple(tuple(f.arc_deg) for f in self.faults if isinstance(f, Occlusion))
        return Scene(pipe=Pipe(self.pipe_diameter_mm, tuple(self.centre_mm)),
                     laser=self.truth.laser, camera_rotation_deg=self.truth.camera_rotation_deg,
                     occluded_arcs_deg=arcs)


def true_geometry(scenario: Scenario, laser_distance_mm: float) -> SensorGeometry:
    """The rig's true camera mounting and laser plane: nominal unless the scenario misaligns them."""
    mis = scenario.misalignment()
    if mis is None:
        return SensorGeometry(LaserPlane(laser_distance_mm))
    return SensorGeometry(
        LaserPlane(laser_distance_mm + mis.laser_distance_error_mm, mis.laser_pitch_deg,
                   mis.laser_roll_deg), mis.camera_rotation_deg)


class World:
    """The pipe on its lunette under a scenario. ``lunette``: the true plant's parameters;
    ``camera``: the sensor's camera, which renders the frames unless the scenario names a truth
    lens (``world/lens.py``)."""

    def __init__(self, lunette: LunetteConfig, dt_s: float, pipe_diameter_mm: float,
                 laser_distance_mm: float, camera: OcamCamera):
        self.lunette_config, self.dt, self.sensor_camera = lunette, dt_s, camera
        self.pipe_diameter_mm, self.laser_distance_mm = pipe_diameter_mm, laser_distance_mm
        self.ideal = SensorGeometry(LaserPlane(laser_distance_mm))
        self.scenario: Scenario | None = None
        self.state: WorldState | None = None

    def reset(self, scenario: Scenario) -> WorldState:
        self.scenario = scenario
        mis = scenario.misalignment()
        self.truth = self.ideal if mis is None else true_geometry(scenario, self.laser_distance_mm)
        self.camera = truth_camera(scenario.truth_lens, self.sensor_camera)
        true = self.lunette_config if scenario.plant is None else scenario.plant.lunette(self.lunette_config)
        self.lunette = Lunette(true.model_copy(update={
            "speed_noise_mm_s": true.speed_noise_mm_s * scenario.noise_scale}))
        self.lunette.reset(scenario.initial_offset_mm, np.random.default_rng(scenario.plant_seed))
        self.step_count, self.t = 0, 0.0
        self._started()
        return self._snapshot()

    def step(self, command: np.ndarray) -> tuple[WorldState, np.ndarray]:
        """Advance one period with ``command`` (mm/s, already limited); returns the new state
        and the command the motors applied."""
        faults = self.state.faults  # those active over this step: set at its start
        stalled = (False, False) if not faults else tuple(
            any(isinstance(f, ActuatorStall) and f.axis == i for f in faults) for i in range(2))
        before = self.lunette.output.copy()
        plant = self.scenario.plant
        if plant is not None:  # the drive's gain; its static friction acts as a command arrives
            command = np.asarray(command, float) * plant.motor_gain
        applied = self.lunette.step(command, self.dt, stalled,
                                    0.0 if plant is None else plant.stiction_mm_s)
        self.step_count += 1
        self.t = self.step_count * self.dt
        self._moved(before)
        return self._snapshot(), applied

    @property
    def at_travel_limit(self) -> bool:
        return self.lunette.at_travel_limit

    def true_centre_mm(self) -> np.ndarray:
        """Where the lunette and the disturbance put the pipe's centre now."""
        return self.lunette.output + self.scenario.disturbance_mm(self.t)

    # Hooks for a world that lives elsewhere (the seed protocol's served rig).
    def _started(self) -> None:
        """Called once the episode's lunette is in place, before the first state."""

    def _moved(self, lunette_before: np.ndarray) -> None:
        """Called after each step's motion, before its state is taken."""

    def _centre(self, disturbance: np.ndarray) -> np.ndarray:
        return self.lunette.output + disturbance

    def _snapshot(self) -> WorldState:
        disturbance = self.scenario.disturbance_mm(self.t)
        self.state = WorldState(self.step_count, self.t, self._centre(disturbance), disturbance,
                                self.lunette.output, self.scenario.active_faults(self.t),
                                self.scenario, self.truth, self.pipe_diameter_mm, self.camera)
        return self.state
