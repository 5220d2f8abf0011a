"""The rig as a controller may know it: the lunette's nominal parameters, the control period
and delays, the camera model, the geometry the sensor assumes, the pipe's nominal size.

This module describes; it simulates nothing and holds no truth. The world (``envs/world/``)
simulates a lunette from a :class:`LunetteConfig` (the truth, which a scenario may make differ
from the nominal one); a controller receives a :class:`RigModel` and never imports the world.
The presets' reasons are in ``world/lunette.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .sensing.camera import OcamCamera
from .sensing.geometry import SensorGeometry


class LunetteConfig(BaseModel):
    """Parameters of both axes (mm, s). ``None`` for a limit means no limit (infinity and NaN
    are refused: a typo)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    tau_s: float = Field(0.05, ge=0.0, description="speed-loop time constant; 0 = ideal")
    speed_limit_mm_s: float | None = Field(100.0, gt=0.0)
    accel_limit_mm_s2: float | None = Field(500.0, gt=0.0)
    travel_limit_mm: float | None = Field(450.0, gt=0.0)
    deadband_mm_s: float = Field(0.0, ge=0.0, description="commands smaller than this are 0")
    backlash_mm: float = Field(0.0, ge=0.0, description="play between motor and pipe")
    speed_noise_mm_s: float = Field(0.2, ge=0.0, description="std of the speed, per period")
    command_delay_steps: int = Field(0, ge=0, le=50)
    move_time_s: float | None = Field(None, gt=0.0, description=(
        "how long each command moves the axes; None: the control period. The seed's Unity "
        "server moves the rig for one frame time (1/60 s) per command while its loop's clock "
        "advances 0.01 s (docs/seed.md)"))

    @model_validator(mode="after")
    def _lag_needs_no_accel_limit_alone(self):
        if self.tau_s == 0 and self.accel_limit_mm_s2 is not None:
            raise ValueError("accel_limit_mm_s2 needs tau_s > 0 (an ideal speed loop jumps)")
        if self.move_time_s is not None and self.tau_s != 0:
            raise ValueError("move_time_s: a command moving the axes for a fixed time is the "
                             f"seed's ideal speed loop: it needs tau_s = 0, got {self.tau_s:g}")
        return self


PRESETS: dict[str, dict] = {
    "lunette": {"lunette": {}, "dt_s": 0.02, "horizon_steps": 600, "measurement_delay_steps": 1},
    "seed": {
        "lunette": {"tau_s": 0.0, "speed_limit_mm_s": None, "accel_limit_mm_s2": None,
                    "travel_limit_mm": None, "speed_noise_mm_s": 0.0, "command_delay_steps": 1,
                    "move_time_s": 1 / 60},
        "dt_s": 0.01, "horizon_steps": 100, "measurement_delay_steps": 0,
    },
}


@dataclass(frozen=True)
class RigModel:
    """What a controller may know about the rig: the models, never the scenario's truth.

    The lunette's nominal parameters, the control period and delays, the camera model and the
    sensor geometry the measurement assumes (nominal or calibrated), the pipe's nominal size.
    """

    lunette: LunetteConfig
    dt_s: float
    horizon_steps: int
    measurement_delay_steps: int
    camera: OcamCamera
    geometry: SensorGeometry
    pipe_diameter_mm: float

    @property
    def speed_limit(self) -> float:
        return self.lunette.speed_limit_mm_s or 10000.0

    @property
    def move_time_s(self) -> float:
        """How long each command moves the axes: the control period, or the seed server's
        frame time (``LunetteConfig.move_time_s``)."""
        return self.lunette.move_time_s or self.dt_s
