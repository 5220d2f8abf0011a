"""The warm start by imitation (benchmarks/jobs/imitation.py): DAgger with a classical teacher
relabelling the learner's states, its config's refusals, and its place in a training run."""

import json

import numpy as np
import pytest
import torch

from pipealign.benchmarks.jobs import imitation
from pipealign.benchmarks.jobs.training import build_model, train, training_envs
from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.controllers import make_controller
from pipealign.controllers.ppo_features import command_of_action
from pipealign.controllers.ppo_policy import deterministic_action
from pipealign.envs.pipe_align_env import PipeAlignEnv


def dagger_config(**imitate) -> TrainConfig:
    return TrainConfig.model_validate({
        "name": "dagger",
        "env": {"sensing": "fast", "resolution": 640, "horizon_steps": 60},
        "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
        "imitation": {"teacher": "pid_pbvs", "params": {"gains": "manual", "kp": 3.0}, "iterations": 3,
                      "steps": 40, "epochs": 20, "batch_size": 256, "learning_rate": 3e-3, **imitate},
        "train": {"total_timesteps": 256, "n_envs": 4, "vec_env": "batched", "eval_freq": 10**6,
                  "checkpoint_freq": 10**6},
        "split": {"eval_episodes": 1}})


def test_the_teachers_command_maps_to_the_action_that_commands_it():
    limit = np.full((3, 1), 100.0)
    law = np.array([[100.0, -100.0], [25.0, -4.0], [0.0, 250.0]])  # the last past the limit
    np.testing.assert_allclose(command_of_action(imitation.teacher_action(law, limit), 100.0),
                               np.clip(law, -100.0, 100.0), atol=1e-4)


def test_a_teacher_that_estimates_on_its_own_command_is_told_the_one_that_ran():
    rig = PipeAlignEnv(resolution=640, sensing="fast").rig_model()
    mpc, pid = make_controller("mpc", rig, {}), make_controller("pid_pbvs", rig, {})
    imitation.follow(mpc, np.array([12.0, -3.0]))
    imitation.follow(pid, np.array([12.0, -3.0]))  # no estimate of its own command: untouched
    np.testing.assert_array_equal(mpc.u_prev, [12.0, -3.0])
    assert not hasattr(pid, "u_prev")


def test_a_rollout_runs_the_command_it_chose_even_against_the_teachers():
    """DAgger's rollouts are the policy's own: a command opposite to the teacher's, a whole
    speed limit from it or more, runs as it is (not law + a bounded correction)."""
    cfg = dagger_config()
    env = training_envs(imitation.teacher_config(cfg)).venv
    env.reset()
    for _ in range(3):
        env.step(np.zeros((4, 2)))
    law = env.law_commands.copy()
    chosen = -np.sign(law) * env.speed_limit  # the far side of the box from the teacher
    chosen[law == 0] = env.speed_limit
    env.command_async(chosen * 1.5)  # past the limit: clipped to it
    obs, *_ = env.step_wait()
    np.testing.assert_allclose(obs[:, 4:6] * env.speed_limit, chosen, atol=1e-4)
    env.close()


def _gap(policy, x, y) -> float:
    with torch.no_grad():
        a = deterministic_action(policy, torch.from_numpy(x)).numpy()
    return float(np.mean((np.clip(a, -1.2, 1.2) - y) ** 2))


def test_dagger_fits_the_policy_to_the_teacher_on_the_states_it_visits_itself():
    cfg = dagger_config()
    model, _ = build_model(cfg, training_envs(cfg), seed=0)
    # The teacher's actions on states the untrained policy does not choose between.
    env = training_envs(imitation.teacher_config(cfg)).venv
    obs = env.reset()
    xs, ys = [], []
    for _ in range(30):
        xs.append(obs.copy())
        ys.append(imitation.teacher_action(env._law, np.full((4, 1), env.speed_limit)))
        obs, *_ = env.step(np.zeros((4, 2)))
    x, y = np.concatenate(xs), np.concatenate(ys)
    before = _gap(model.policy, x, y)
    critic = model.policy.value_net.weight.detach().clone()
    lines = []
    record = imitation.imitate(cfg, model, 0, training_envs(imitation.teacher_config(cfg)), lines.append)
    assert len(lines) == 3 and lines[-1].startswith("imitation: iteration 3 of 3, 480 states")
    assert [i["states"] for i in record["iterations"]] == [160, 320, 480]
    assert [i["rolled_out_by"] for i in record["iterations"]] == ["teacher", "policy", "policy"]
    assert record["env_steps"] == 3 * 40 * 4 and record["teacher"] == "pid_pbvs"
    assert _gap(model.policy, x, y) < 0.2 * before  # it learned the teacher's law
    torch.testing.assert_close(model.policy.value_net.weight, critic)  # the critic left for the RL
    again, _ = build_model(cfg, training_envs(cfg), seed=0)
    # the same seed: the same policy, to the bit
    imitation.imitate(cfg, again, 0, training_envs(imitation.teacher_config(cfg)))
    for a, b in zip(model.policy.parameters(), again.policy.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_a_training_run_counts_the_imitations_env_steps_and_records_it(tmp_path):
    cfg = dagger_config(iterations=1, steps=16, epochs=1)
    rec = train(cfg, tmp_path / "seed0", seed=0, progress=False)
    with pytest.raises(ValueError, match="--resume: a checkpoint of an imitation recipe"):
        train(cfg, tmp_path / "again", seed=0, resume=tmp_path / "seed0" / "model.zip", progress=False)
    run = json.loads((tmp_path / "seed0" / "run.json").read_text())
    assert run["imitation"]["env_steps"] == 16 * 4 and run["imitation"]["teacher"] == "pid_pbvs"
    assert rec["total_timesteps"] >= 16 * 4 + 256  # the imitation's steps, then the RL's
    assert json.loads((tmp_path / "seed0" / "config.json").read_text())["imitation"]["teacher"] == "pid_pbvs"


@pytest.mark.parametrize("change, says", [
    ({"algorithm": "sac", "ppo": None, "sac": {}}, "imitation: a pure PPO policy's warm start"),
    ({"residual": {"controller": "pid_pbvs"}}, "with a residual"),
    ({"train": {"vec_env": "dummy"}}, "imitation: the teacher runs in the batched training env"),
    ({"imitation": {"teacher": "ppo"}}, "'ppo': a teacher is a classical controller that reads observations"),
    ({"imitation": {"teacher": "time_optimal_oracle"}}, "a teacher is a classical controller"),
    ({"imitation": {"teacher": "no_such_law"}}, "'no_such_law' is not a registered controller"),
    ({"ppo": {"lr_schedule": "linear"}}, "a decaying ppo.lr_schedule"),
    ({"imitation": {"teacher": "mpc", "iterations": 0}}, "imitation.iterations"),
])
def test_an_imitation_the_recipe_cannot_run_is_refused_naming_the_field(change, says, tmp_path):
    doc = dagger_config().model_dump(mode="json")
    for key, value in change.items():
        doc[key] = ({**doc[key], **value} if isinstance(value, dict) and isinstance(doc.get(key), dict)
                    else value)
    path = tmp_path / "recipe.yaml"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=says):
        load_train_config(path)


def test_a_teachers_tuned_params_must_be_its_own(tmp_path):
    doc = dagger_config().model_dump(mode="json")
    doc["imitation"] = {"teacher": "mpc", "tuned": "configs/tuned/suite/pid_pbvs.yaml"}
    path = tmp_path / "recipe.yaml"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="imitation.tuned: .* tuned 'pid_pbvs', and imitation.teacher is"):
        load_train_config(path)
    doc["imitation"]["tuned"] = "configs/tuned/suite/mpc.yaml"
    path.write_text(json.dumps(doc))
    params = load_train_config(path).imitation.params
    assert params["horizon"] == 34  # the tuned MPC's


def test_the_dagger_recipe_is_the_suites_pure_ppo_with_the_warm_start_alone():
    from pathlib import Path

    configs = Path(__file__).resolve().parents[1] / "configs"
    noent = load_train_config(configs / "ppo_suite_settle_8m_noent.yaml").model_dump(mode="json")
    dagger = load_train_config(configs / "ppo_suite_dagger_mpc.yaml").model_dump(mode="json")
    differing = {k for k in noent.keys() | dagger.keys() if noent.get(k) != dagger.get(k)}
    assert differing == {"name", "imitation", "train", "curve"}
    assert {k for k in noent["train"] if noent["train"][k] != dagger["train"][k]} == {"total_timesteps"}
    assert {k for k in noent["curve"] if noent["curve"][k] != dagger["curve"][k]} == {"keep"}
    assert dagger["imitation"]["teacher"] == "mpc" and dagger["imitation"]["params"]["horizon"] == 34
