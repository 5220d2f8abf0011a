"""How the env senses the world: one strategy, chosen once when the env is built.

Each turns the truth of a step (:class:`~pipealign.envs.world.world.WorldState`) into what the
sensor measured (:class:`~pipealign.envs.sensing.perception.Measurement`):

* :class:`ImageSensing` renders the frame (incrementally) and runs the full perception on it;
* :class:`FastSensing` projects the ring's points with the image pipeline's level of pixel
  noise and fits them (for RL training: a model of the sensor, not the sensor);
* :class:`RemoteSensing` measures the frames a server speaking the seed's protocol sends;
* :class:`NoSensing` measures nothing (ground-truth controllers' episodes).

``reset(geometry, options, world_camera)`` starts an episode (``geometry``: what the sensor
assumes, nominal or calibrated; ``world_camera``: the lens that renders the frames, the
sensor's own unless the scenario names a truth lens); ``measure(state)`` senses one step;
``frame`` is the last frame rendered or received (None when there was none), for ``render()``
and image observations.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numba import njit

from .seed_protocol.client import SeedClient
from .sensing.camera import OcamCamera
from .sensing.geometry import SensorGeometry
from .sensing.perception import (
    Measurement,
    PerceptionOptions,
    RingSensor,
    fine_azimuths,
    validity_reason,
)
from .world.fast_sensor import FAST_POINTS, fit_is_valid, kernel_inputs, measure_projected_ring, ring_at
from .world.render import FrameRenderer, RenderOptions
from .world.scenario import DroppedFrames, Glare, LaserPowerDrop, Occlusion
from .world.world import WorldState


def frame_dropped(state: WorldState) -> bool:
    return any(isinstance(f, DroppedFrames) and f.dropped(state.step, state.t_s)
               for f in state.faults)


def laser_power_scale(state: WorldState) -> float:
    return min((f.scale for f in state.faults if isinstance(f, LaserPowerDrop)), default=1.0)


def occluded_arcs(faults) -> np.ndarray:
    """The occluded arcs of ``faults`` as fast sensing's kernel takes them: (start, span) deg."""
    return np.array([(f.arc_deg[0], (f.arc_deg[1] - f.arc_deg[0]) % 360.0)
                     for f in faults if isinstance(f, Occlusion)], float).reshape(-1, 2)


DROPPED = Measurement(False, "dropped frame")


class Sensing:
    """The strategy's interface; subclasses implement :meth:`measure`."""

    def __init__(self, camera: OcamCamera, geometry: SensorGeometry):
        self.camera, self.geometry = camera, geometry
        self.frame: np.ndarray | None = None

    def reset(self, geometry: SensorGeometry, options: RenderOptions,
              world_camera: OcamCamera | None = None) -> None:
        """A new episode: the assumed geometry, the frame's look (its noise already scaled),
        the lens that renders (default: the sensor's camera)."""
        self.geometry, self.options = geometry, options
        self.world_camera = world_camera or self.camera
        self.frame = None

    def lose_track(self) -> None:
        """The ring cannot be where it was (a dropped frame, the camera at the wall)."""

    def measure(self, state: WorldState) -> Measurement:
        raise NotImplementedError


class NoSensing(Sensing):
    def measure(self, state: WorldState) -> Measurement:
        if frame_dropped(state):
            return DROPPED
        return Measurement(False, "no sensing (a ground-truth controller's episode)")


class ImageSensing(Sensing):
    """Render the true scene, measure it with the assumed geometry (``RingSensor`` tracks)."""

    def __init__(self, camera: OcamCamera, geometry: SensorGeometry):
        super().__init__(camera, geometry)
        self.sensor = RingSensor(camera, geometry, PerceptionOptions())

    def reset(self, geometry: SensorGeometry, options: RenderOptions,
              world_camera: OcamCamera | None = None) -> None:
        super().reset(geometry, options, world_camera)
        self.sensor.geometry = geometry
        self.sensor.reset()
        self.renderer = FrameRenderer(self.world_camera)  # nothing carries over between episodes
        self._last_pose: tuple[float, np.ndarray] | None = None

    def lose_track(self) -> None:
        self.sensor.reset()

    def measure(self, state: WorldState) -> Measurement:
        if frame_dropped(state):
            self.lose_track()
            self.frame = None
            return DROPPED
        power = laser_power_scale(state)
        glare = sum(f.spots for f in state.faults if isinstance(f, Glare))
        options = self.options
        if glare or power != 1.0:
            options = replace(options, glare_spots=options.glare_spots + glare,
                              laser_power_scale=power)
        seed = np.random.SeedSequence([state.scenario.noise_seed, state.step])
        blur = options.realism is not None and options.realism.exposure_s > 0
        velocity = self._velocity(state) if blur else (0.0, 0.0)  # only motion blur uses it
        self.frame = self.renderer.render(state.scene(), options, seed, velocity)
        return self.sensor.measure(self.frame)

    def _velocity(self, state: WorldState) -> tuple[float, float]:
        """The pipe's speed over the last step (mm/s): what smears the frame (motion blur)."""
        last, self._last_pose = self._last_pose, (state.t_s, state.centre_mm)
        if last is None or state.t_s <= last[0]:
            return (0.0, 0.0)
        v = (state.centre_mm - last[1]) / (state.t_s - last[0])
        return (float(v[0]), float(v[1]))


class RemoteSensing(ImageSensing):
    """Measure the served frame. The server draws its own scene (the protocol cannot carry the
    scenario's sensor faults); a dropped frame is still fetched, so the server's frame count
    stays the step count."""

    def __init__(self, camera: OcamCamera, geometry: SensorGeometry, client: SeedClient):
        super().__init__(camera, geometry)
        self.client = client

    def measure(self, state: WorldState) -> Measurement:
        frame = self.client.image(self.camera.height, self.camera.width)
        if frame_dropped(state):
            self.lose_track()
            self.frame = None
            return DROPPED
        self.frame = frame
        return self.sensor.measure(frame)


def fast_noise_px(resolution: int) -> float:
    """Fast sensing's radial pixel noise, measured on the image pipeline's ring points (per-point
    residual of the fit): 0.035 px at 1920, 0.065 px at 640; a power law in between."""
    return 0.035 * (1920 / resolution) ** 0.56


_FAST_NOISE_BANK = np.random.default_rng(0xFA57).standard_normal(1 << 16)
FAST_NOISE_BANK = _FAST_NOISE_BANK  # read by the batched env's kernel


@njit(cache=True)
def fast_noise_start(noise_seed: int, frame_index: int, bank_size: int) -> int:
    """Where one frame's FAST_POINTS draws start in the bank: a hash of (noise seed, frame)."""
    h = np.uint64(noise_seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(frame_index) * np.uint64(
        0xBF58476D1CE4E5B9)
    h = (h ^ (h >> np.uint64(31))) * np.uint64(0x94D049BB133111EB)
    return int((h ^ (h >> np.uint64(29))) % np.uint64(bank_size - FAST_POINTS))


def fast_noise_draws(noise_seed: int, frame_index: int) -> np.ndarray:
    """FAST_POINTS standard normals for one frame: a window of a fixed bank at a place hashed
    from (noise seed, frame) (a SeedSequence per frame would cost more than the whole step)."""
    start = fast_noise_start(noise_seed, frame_index, len(_FAST_NOISE_BANK))
    return _FAST_NOISE_BANK[start:start + FAST_POINTS]


class FastSensing(Sensing):
    """Project the true ring's FAST_POINTS points through the world's lens, perturb them
    radially and fit them with the sensor's camera and assumed geometry (``world.fast_sensor``:
    ``fast_sensor.project_ring`` then ``measure_ring`` without outlier rejection, and the IBVS feature, in
    one compiled pass).

    Their noise is scaled up so that the fitted centre is as noisy as the image pipeline's,
    which fits ``fine_azimuths()`` points; ``per_point_px`` defaults to :func:`fast_noise_px`.
    """

    def __init__(self, camera: OcamCamera, geometry: SensorGeometry, pipe_diameter_mm: float,
                 laser_power: float, per_point_px: float | None = None):
        super().__init__(camera, geometry)
        per_point = fast_noise_px(camera.width) if per_point_px is None else per_point_px
        n_image = fine_azimuths(camera, PerceptionOptions())
        self.noise_px = per_point * math.sqrt(FAST_POINTS / n_image)
        self.options_fit = PerceptionOptions(min_points=FAST_POINTS // 4)
        self.pipe_diameter_mm, self.laser_power = pipe_diameter_mm, laser_power
        self._key = None

    def measure(self, state: WorldState) -> Measurement:
        self.frame = None
        if frame_dropped(state):
            return DROPPED
        if laser_power_scale(state) * self.laser_power < 40.0:  # too dim for the extraction
            return Measurement(False, "laser ring not found (laser too dim)")
        return self.project_and_fit(state, fast_noise_draws(state.scenario.noise_seed, state.step))

    def project_and_fit(self, state: WorldState, noise: np.ndarray) -> Measurement:
        """The compiled pass for ``state`` with ``noise`` (FAST_POINTS standard normals)."""
        k = self._inputs(state)
        ring, wall = np.empty((FAST_POINTS, 3)), np.empty(9)
        x, y = state.centre_mm
        _, normal, offset, along, axis = k["ring"]
        ring_at(float(x), float(y), state.truth.laser.distance_mm, k["ring"][0], normal, offset,
                along, axis, k["wall_axes"], ring, wall)
        arcs = occluded_arcs(state.faults)
        rc, out = measure_projected_ring(ring, k["true_cam_to_rig"], wall, arcs, k["lens"],
                                         k["invpol"], k["assumed_lens"], k["ss"], noise,
                                         self.noise_px * state.scenario.noise_scale,
                                         k["assumed_cam_to_rig"], k["plane"])
        n = int(out[0])
        if n < self.options_fit.min_points:
            return Measurement(False, f"laser ring not found ({n} laser points)", n_points=n)
        cu, cv, radius, rms, arc = (float(x) for x in out[1:6])
        if not math.isfinite(radius):
            return Measurement(False, "no circle fits the laser points", n_points=n)
        c3 = self.geometry.laser.origin + cu * k["u"] + cv * k["v"]
        o = self.options_fit
        valid = fit_is_valid(n, arc, rms, radius, o.min_points, o.min_arc_deg, o.max_residual_fraction)
        return Measurement(
            valid=valid, reason="" if valid else validity_reason(n, arc, rms, radius, o),
            centre_mm=(float(c3[0]), float(-c3[1])), diameter_mm=2 * radius,
            residual_rms_mm=rms, n_points=n, ring_rc=rc,
            features=out[6:9].copy() if out[9] == 1.0 else None)

    def _inputs(self, state: WorldState) -> dict:
        # Built only when the rig changes: it costs more than the kernel.
        key = (self.pipe_diameter_mm, state.truth, self.geometry, state.camera)
        if self._key != key:
            self._k = kernel_inputs(state.camera, self.pipe_diameter_mm, state.truth, self.geometry,
                                    self.camera)
            self._key = key
        return self._k
