"""A residual policy (``controllers/residual.py``): the tuned law's command plus a bounded
learned correction, starting from the law itself, with the law named by its model folder."""

import json
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv
from pipealign.benchmarks.jobs.training import train
from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.controllers import make_controller
from pipealign.controllers.residual import ResidualSpec, residual_command
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.vector_env import PipeAlignVectorEnv
from pipealign.envs.world.scenario import Randomisation, randomised_scenario

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(sensing="fast", resolution=640, horizon_steps=90)
LAW = ResidualSpec(controller="pid_pbvs", params={"gains": "manual", "kp": 4.8}, bound=0.5)


def _scenarios(n):
    return [randomised_scenario(Randomisation(), 5, i, 1.8) for i in range(n)]


def test_the_correction_is_bounded_and_the_sum_within_the_speed_limit():
    law = np.array([[90.0, -10.0], [0.0, 0.0]])
    got = residual_command(law, np.array([[1.0, -3.0], [-0.2, 0.4]]), 0.5, 100.0)
    np.testing.assert_array_equal(got, [[100.0, -60.0], [-10.0, 20.0]])


def test_a_zero_correction_on_the_batched_env_is_the_law_itself():
    """Training starts from the law: with a zero action every sub-env moves as the classical
    controller moves a single env, across an episode's end (each law reset with its env)."""
    scs = _scenarios(3)
    venv = PipeAlignVectorEnv(3, autoreset_mode="same-step", **ENV)
    sb3 = BatchedPolicyVecEnv(venv, 0, residual=LAW)
    venv.scenario_stream = lambda i, k: scs[(i + k) % 3]
    sb3.reset()
    singles = [PipeAlignEnv(**ENV) for _ in range(3)]
    laws = [make_controller("pid_pbvs", e.rig_model(), LAW.params) for e in singles]
    obs = [e.reset(options={"scenario": scs[i]})[0] for i, e in enumerate(singles)]
    episode = [0, 0, 0]
    for _ in range(120):  # past the 90-step horizon
        sb3.step_async(np.zeros((3, 2)))
        _, _, dones, _ = sb3.step_wait()
        for i, e in enumerate(singles):
            obs[i], _, term, trunc, info = e.step(laws[i].act(obs[i]))
            np.testing.assert_array_equal(venv.applied[i], info["applied_command_mm_s"])
            if term or trunc:
                assert dones[i]
                episode[i] += 1
                laws[i].reset()
                obs[i], _ = e.reset(options={"scenario": scs[(i + episode[i]) % 3]})
            else:
                np.testing.assert_array_equal(venv.truth[i, :2], info["true_centre_mm"])
    assert episode == [1, 1, 1]


def _residual_recipe(**extra) -> TrainConfig:
    return TrainConfig.model_validate({
        "name": "tiny-residual", "env": {"sensing": "fast", "resolution": 640, "horizon_steps": 64},
        "residual": LAW.model_dump(), "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                             "log_std_init": -2.3},
        "train": {"total_timesteps": 128, "n_envs": 2, "vec_env": "batched", "eval_freq": 128,
                  "checkpoint_freq": 128}, "split": {"eval_episodes": 1}, **extra})


@pytest.fixture(scope="module")
def residual_model(tmp_path_factory):
    """A residual model trained a moment: its action layer still near zero."""
    root = tmp_path_factory.mktemp("residual")
    train(_residual_recipe(), root / "seed0", seed=0, progress=False)
    return root


def test_the_entry_runs_its_folders_law_and_starts_from_it(residual_model):
    import torch

    env = PipeAlignEnv(**ENV)
    rig = env.rig_model()
    ctl = make_controller("ppo_residual", rig, {"models_dir": str(residual_model)})
    assert ctl.law.spec == LAW  # the law its model folder's recipe names
    law = make_controller("pid_pbvs", rig, LAW.params)
    with torch.no_grad():
        ctl.model.policy.action_net.weight.zero_()  # as training begins
    obs, _ = env.reset(seed=3)
    for _ in range(40):
        u = ctl.act(obs)  # the law's, within the speed limit as the env takes it
        np.testing.assert_array_equal(u, np.clip(law.act(obs), -rig.speed_limit, rig.speed_limit))
        obs, *_ = env.step(u)
    assert (residual_model / "seed0" / "config.json") in ctl.episode_inputs(ctl.config)


def test_training_zero_initialises_the_correction():
    from pipealign.benchmarks.jobs.training import build_model, training_envs

    model, venv = build_model(_residual_recipe(), training_envs(_residual_recipe()), seed=0)
    assert not model.policy.action_net.weight.any()
    venv.close()


def test_a_pure_model_folder_is_not_a_residual_entry(tmp_path):
    (tmp_path / "seed0").mkdir()
    for name in ("model.zip", "vecnormalize.npz"):
        (tmp_path / "seed0" / name).write_bytes(b"x")
    (tmp_path / "seed0" / "config.json").write_text(json.dumps({"name": "pure"}))
    with pytest.raises(ValueError, match="names no residual law"):
        make_controller("ppo_residual", PipeAlignEnv(**ENV).rig_model(), {"models_dir": str(tmp_path)})


@pytest.mark.parametrize("residual, message", [
    ({"controller": "ppo"}, "classical controller"),
    ({"controller": "time_optimal_oracle"}, "classical controller"),
    ({"controller": "no_such_law"}, "not a registered controller"),
    ({"controller": "pid_pbvs", "bound": 1.5}, "bound"),
])
def test_the_law_is_a_classical_controller_with_observations_only(residual, message):
    with pytest.raises(ValueError, match=message):
        _residual_recipe(residual=residual)


def test_a_residual_recipe_reads_the_tuned_law_and_names_a_mismatch(tmp_path):
    cfg = load_train_config(ROOT / "configs" / "ppo_residual.yaml")
    import yaml

    tuned = yaml.safe_load((ROOT / "configs" / "tuned" / "suite" / "pid_pbvs.yaml").read_text())
    assert cfg.residual.params == tuned["params"] and cfg.controller == "ppo_residual"
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump({"include": [str(ROOT / "configs" / "ppo_residual.yaml")],
                                      "residual": {"controller": "ibvs"}}))
    with pytest.raises(ValueError, match="residual.tuned: .* tuned 'pid_pbvs'"):
        load_train_config(recipe)
    with pytest.raises(ValueError, match="residual: a correction trained by PPO"):
        _residual_recipe(algorithm="sac", ppo=None, sac={})
