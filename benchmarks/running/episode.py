"""One episode: a task (variant, controller, frozen scenario, env and controller configs) run to
its horizon in this process, its whole trajectory returned as arrays (or its failure, with the
traceback). The runner (``runner.py``) decides where and when; this module is what an episode
*is*, and its source is part of every stored episode's code key (``store.py``)."""

from __future__ import annotations

import traceback
from dataclasses import dataclass

import numpy as np

from pipealign.benchmarks.spec.config import ControllerSpec
from pipealign.controllers import ControllerConfig, controller_class, make_controller
from pipealign.envs.config import EnvConfig
from pipealign.envs.world.scenario import Scenario


@dataclass(frozen=True)
class Task:
    variant: str
    controller: ControllerSpec
    scenario: Scenario
    env: EnvConfig  # the variant's env, validated
    training_seed: int
    controller_config: ControllerConfig  # the controller's own Config, the training seed set

    @property
    def key(self) -> tuple[str, str, str, int]:
        """(variant, controller label, scenario id, training seed: 0 for untrained ones)."""
        return (self.variant, self.controller.key, self.scenario.id, self.training_seed)


_ENVS: dict = {}


def _env(cfg: EnvConfig):
    """A worker's env for ``cfg`` (kept: building one costs more than a short episode), keyed
    by the typed config's canonical JSON."""
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    key = cfg.model_dump_json()
    if key not in _ENVS:
        if len(_ENVS) >= 4:
            _ENVS.pop(next(iter(_ENVS))).close()
        _ENVS[key] = PipeAlignEnv(config=cfg)
    return _ENVS[key]


def run_episode(task: Task) -> dict:
    """One episode: the whole trajectory as arrays, or a failure with its traceback."""
    try:
        oracle = controller_class(task.controller.name).uses_ground_truth
        # An oracle never reads a frame.
        env = _env(task.env.model_copy(update={"sensing": "none"}) if oracle else task.env)
        obs, info = env.reset(seed=0, options={"scenario": task.scenario})
        # After reset: a snapshot calibration sets the geometry the controller may know.
        ctl = make_controller(task.controller.name, env.rig_model(), task.controller_config)
        if ctl.wants_teaching:
            ctl.teach(env.aligned_observation())
        rec = {k: [] for k in ("t_s", "true_centre_mm", "measured_centre_mm", "command_mm_s",
                               "valid", "lunette_mm")}
        failure = ""
        while True:
            u = ctl.act(obs, info) if oracle else ctl.act(obs)  # the truth only to oracles
            obs, _, term, trunc, info = env.step(u)
            rec["t_s"].append(info["t_s"])
            rec["true_centre_mm"].append(info["true_centre_mm"])
            rec["measured_centre_mm"].append(obs["centre_mm"])
            rec["command_mm_s"].append(info["applied_command_mm_s"])
            rec["valid"].append(bool(obs["valid"][0]))
            rec["lunette_mm"].append(info["lunette_mm"])
            if term or trunc:
                failure = info["failure"]
                break
        arrays = {k: np.asarray(v, float if k != "valid" else bool) for k, v in rec.items()}
        arrays["compute_s"] = np.asarray(ctl.compute_times_s, float)
        arrays["segments_s"] = np.asarray(task.scenario.segment_starts_s(env.horizon * env.dt))
        arrays["horizon_s"] = np.asarray(env.horizon * env.dt)
        return {"ok": True, "arrays": arrays, "failure": failure,
                "flags": [f for f in ctl.flags() if f]}
    except Exception:  # noqa: BLE001 - one bad episode must not stop the others
        return {"ok": False, "traceback": traceback.format_exc()}
