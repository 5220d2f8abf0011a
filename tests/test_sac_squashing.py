"""SAC's squashing (controllers/sac_policy.py, issue 40 item 2): the opt-in ``tanh`` reaches the
speed limit at a finite mean; the committed models keep ``tanh(m)|tanh(m)|``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pipealign.benchmarks.jobs.training import build_model, training_envs
from pipealign.benchmarks.spec.train_config import TrainConfig
from pipealign.controllers import make_controller
from pipealign.controllers.ppo import command_of_action, save_normalisation
from pipealign.controllers.ppo_features import FeatureHistory, policy_features
from pipealign.controllers.sac_policy import TANH_REACH, SquashedActions, interface_action
from pipealign.envs.pipe_align_env import PipeAlignEnv

LIMIT = 100.0


def _observation(e, u):
    return {"centre_mm": np.asarray(e, np.float32), "previous_command": np.asarray(u, np.float32),
            "valid": np.array([1], np.int8), "age_steps": np.array([0.0], np.float32)}


def _command(y, squashing):
    return command_of_action(interface_action(y, squashing), LIMIT)


def test_tanh_is_the_limit_from_its_reach_on_odd_and_linear_below():
    y = np.linspace(-1, 1, 201)
    u = _command(y, "tanh")
    np.testing.assert_allclose(u, np.clip(y / TANH_REACH, -1, 1) * LIMIT, rtol=1e-12, atol=1e-12)
    assert np.all(np.abs(u[np.abs(y) >= TANH_REACH]) == LIMIT)  # the limit itself, not near it
    np.testing.assert_array_equal(_command(-y, "tanh"), -u)
    np.testing.assert_array_equal(_command(y, "signed-square"), y * np.abs(y) * LIMIT)
    with pytest.raises(ValueError, match="squashing: one of signed-square, tanh"):
        interface_action(0.5, "sigmoid")


def test_far_from_the_axis_the_committed_actor_under_tanh_commands_the_limit():
    # The committed seed 0's actor, 150-420 mm off and moving in at the limit: its signed square
    # stays short of the limit; the same actions under tanh are the limit.
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("sac", env.rig_model(), {"models_dir": "results/models/sac_suite_tuned"})
    for r in (150.0, 300.0, 420.0):
        ctl.reset()
        for _ in range(10):  # a full history of frames
            x = torch.from_numpy(ctl.features(_observation([r, 0.0], [-LIMIT, 0.0])).astype(np.float32))
        with torch.no_grad():
            y = ctl.model.policy.actor(x, deterministic=True)[0].numpy()
        assert abs(_command(y, "signed-square")[0]) < 0.98 * LIMIT
        assert _command(y, "tanh")[0] <= -0.99 * LIMIT


def _reference(ctl):
    """The features as the committed path computed them, on a history of the controller's size."""
    return FeatureHistory(ctl.memory.history)


def test_a_committed_sac_model_acts_as_before():
    # The committed path: features -> the actor's tanh of the mean -> the signed square.
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("sac", env.rig_model(), {"models_dir": "results/models/sac_suite_tuned"})
    assert ctl.model.policy.squashing == "signed-square"
    ref = _reference(ctl)
    obs, _ = env.reset(seed=11)
    for _ in range(30):
        u = ctl.act(obs)
        x = torch.from_numpy(ref.push(policy_features(obs, LIMIT)))
        with torch.no_grad():
            y = ctl.model.policy.actor(x, deterministic=True)[0].numpy()
        np.testing.assert_array_equal(u, command_of_action(y, LIMIT))  # tanh(m)|tanh(m)| u_max
        obs, *_ = env.step(u)


def _tiny_sac(squashing: str) -> TrainConfig:
    return TrainConfig.model_validate({
        "name": "tiny", "algorithm": "sac", "ppo": None,
        "env": {"sensing": "fast", "resolution": 640, "horizon_steps": 64},
        "train": {"total_timesteps": 64, "n_envs": 1, "vec_env": "dummy"},
        "sac": {"learning_starts": 32, "batch_size": 16, "squashing": squashing}})


def test_a_new_model_records_tanh_and_its_controller_maps_as_its_training_does(tmp_path, monkeypatch):
    cfg = _tiny_sac("tanh")
    assert cfg.model_dump()["sac"]["squashing"] == "tanh"
    assert "squashing" not in _tiny_sac("signed-square").model_dump()["sac"]  # recipes as before
    model, venv = build_model(cfg, training_envs(cfg), seed=3)
    (tmp_path / "seed0").mkdir()
    model.save(tmp_path / "seed0" / "model.zip")
    save_normalisation(venv, tmp_path / "seed0" / "vecnormalize.npz")
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("sac", env.rig_model(), {"models_dir": str(tmp_path)})
    assert ctl.model.policy.squashing == "tanh"
    ref = _reference(ctl)
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        u = ctl.act(obs)
        x = torch.from_numpy(ref.push(policy_features(obs, LIMIT)))
        with torch.no_grad():
            y = ctl.model.policy.actor(x, deterministic=True)[0].numpy()
        np.testing.assert_array_equal(u, _command(y, "tanh"))
        obs, *_ = env.step(u)
    # Training: the interface (whose signed square makes the command) is sent the same mapping.
    squashed = venv.venv
    assert isinstance(squashed, SquashedActions) and squashed.squashing == "tanh"
    sent = []
    monkeypatch.setattr(squashed.venv, "step_async", sent.append)
    squashed.step_async(np.array([[0.95, -0.3]], np.float32))
    np.testing.assert_allclose(command_of_action(sent[0][0], LIMIT), [LIMIT, -0.3 / TANH_REACH * LIMIT],
                               rtol=1e-6)
