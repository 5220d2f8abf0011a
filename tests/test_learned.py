"""The learned baselines given the same chance: a feature history, SAC, RecurrentPPO, one Monitor,
learning curves in the suite's units and the study of a learned recipe."""

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipealign.benchmarks.jobs.curves import read_curve
from pipealign.benchmarks.jobs.training import train
from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.controllers import make_controller
from pipealign.controllers.ppo import load_policy
from pipealign.controllers.ppo_features import (
    N_FEATURES,
    FeatureHistory,
    PolicyInterface,
    mirror,
    policy_features,
)
from pipealign.envs.pipe_align_env import PipeAlignEnv

ROOT = Path(__file__).resolve().parents[1]


def tiny(algorithm="ppo", history=0, **extra) -> TrainConfig:
    doc = {"name": "tiny", "algorithm": algorithm, "history": history,
           "env": {"sensing": "fast", "resolution": 640, "horizon_steps": 64},
           "train": {"total_timesteps": 512, "n_envs": 2, "vec_env": "dummy", "eval_freq": 256,
                     "checkpoint_freq": 256},
           "split": {"eval_episodes": 1}, **extra}
    if algorithm == "sac":
        doc.update(ppo=None, sac={"learning_starts": 128, "batch_size": 32})
    else:
        doc["ppo"] = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}
    return TrainConfig.model_validate(doc)


def _observation(e, u, valid=1, age=0.0):
    return {"centre_mm": np.asarray(e, float), "previous_command": np.asarray(u, float),
            "valid": np.array([valid]), "age_steps": np.array([age])}


def test_the_history_stacks_the_newest_frame_first_on_zeros_and_forgets_on_reset():
    h = FeatureHistory(2, rows=2)
    for t in (1.0, 2.0, 3.0, 4.0):
        x = h.push(np.full((2, N_FEATURES), t, np.float32))
    assert x.shape == (2, 3 * N_FEATURES)
    scale = np.float32(1 / np.sqrt(2))  # the earlier frames, so the input's norm stays bounded
    np.testing.assert_array_equal(x[0, ::N_FEATURES], [4.0, 3.0 * scale, 2.0 * scale])
    h.reset(np.array([True, False]))
    x = h.push(np.full((2, N_FEATURES), 9.0, np.float32))
    np.testing.assert_array_equal(x[0, ::N_FEATURES], [9.0, 0.0, 0.0])
    np.testing.assert_array_equal(x[1, ::N_FEATURES], [9.0, 4.0 * scale, 3.0 * scale])
    assert mirror(3 * N_FEATURES) == mirror(N_FEATURES) * 3
    with pytest.raises(ValueError, match="not a whole number"):
        mirror(N_FEATURES + 2)  # + 1 is the control period's input (ppo_features.has_period)


def test_without_history_the_policy_sees_exactly_todays_features():
    raw_env = PipeAlignEnv(sensing="fast", resolution=640)
    limit = raw_env.rig_model().speed_limit
    wrapped = PolicyInterface(PipeAlignEnv(sensing="fast", resolution=640), limit)
    assert wrapped.observation_space.shape == (N_FEATURES,)
    x, _ = wrapped.reset(seed=4)
    raw, _ = raw_env.reset(seed=4)
    for _ in range(10):
        np.testing.assert_array_equal(x, policy_features(raw, limit))
        x, *_ = wrapped.step(np.array([0.3, -0.2]))
        raw, *_ = raw_env.step(np.array([0.3 * 0.3, -0.2 * 0.2]) * limit)


def test_the_shipped_memoryless_policy_acts_as_before():
    # The committed suite model through the learned-controller base: the same commands as the
    # path it was committed with (features -> the deterministic action -> the command map).
    import torch

    from pipealign.controllers.ppo import command_of_action, load_policy
    from pipealign.controllers.ppo_policy import deterministic_action

    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("ppo", env.rig_model(), {"models_dir": "results/models/ppo_suite"})
    model, _ = load_policy(ctl.config.model_dir)
    obs, _ = env.reset(seed=11)
    for _ in range(40):
        u = ctl.act(obs)
        x = torch.from_numpy(policy_features(obs, env.rig_model().speed_limit)[None])
        before = command_of_action(deterministic_action(model.policy, x)[0].numpy(),
                                   env.rig_model().speed_limit)
        np.testing.assert_array_equal(u, before)
        obs, *_ = env.step(u)
    assert ctl.memory.history == 0


@pytest.mark.parametrize("algorithm, vec_env", [("ppo", "batched"), ("sac", "dummy")])
def test_a_policy_with_history_is_odd_in_every_stacked_frame_and_rests_on_the_axis(tmp_path, algorithm,
                                                                                   vec_env):
    cfg = tiny(algorithm, history=3)
    cfg = cfg.model_copy(update={"train": cfg.train.model_copy(update={"vec_env": vec_env})})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        train(cfg, tmp_path / "seed0", seed=1, progress=False)
    assert not [w for w in caught if "Monitor" in str(w.message)], "an env wrapped twice"
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller(algorithm, env.rig_model(), {"models_dir": str(tmp_path)})
    assert ctl.memory.history == 3
    path = [_observation([30.0 - 5 * t, -12.0 + t], [20.0 - t, -5.0]) for t in range(5)]
    ctl.reset()
    forward = [ctl.act(o) for o in path]
    ctl.reset()
    mirrored = [ctl.act({**o, "centre_mm": -o["centre_mm"], "previous_command": -o["previous_command"]})
                for o in path]
    np.testing.assert_allclose(np.array(mirrored), -np.array(forward), atol=1e-5)
    ctl.reset()
    rest = [ctl.act(_observation([0.0, 0.0], [0.0, 0.0])) for _ in range(5)]
    np.testing.assert_allclose(rest, 0.0, atol=1e-9)
    # reset() forgets the history: the same path gives the same commands again
    ctl.reset()
    np.testing.assert_array_equal(np.array([ctl.act(o) for o in path]), np.array(forward))


def test_the_batched_env_keeps_a_history_per_sub_env_across_episode_ends():
    from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv
    from pipealign.envs.vector_env import PipeAlignVectorEnv

    venv = PipeAlignVectorEnv(2, config={"sensing": "fast", "resolution": 640, "horizon_steps": 5},
                              autoreset_mode="same-step")
    sb3 = BatchedPolicyVecEnv(venv, history=2)
    x = sb3.reset()
    assert x.shape == (2, 3 * N_FEATURES) and not x[:, N_FEATURES:].any()  # zeros before the start
    for _ in range(5):
        sb3.step_async(np.zeros((2, 2)))
        x, _, dones, infos = sb3.step_wait()
    assert dones.all()
    last = infos[0]["terminal_observation"]
    assert last.shape == (3 * N_FEATURES,) and last[N_FEATURES:].any()  # the ended episode's frames
    assert not x[:, N_FEATURES:].any()  # the new episode starts on zeros


def test_recurrent_ppo_trains_and_its_controller_carries_and_clears_its_state(tmp_path):
    cfg = tiny("recurrent_ppo", recurrent={"lstm_hidden_size": 8})
    train(cfg, tmp_path / "seed0", seed=0, progress=False)
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("recurrent_ppo", env.rig_model(), {"models_dir": str(tmp_path)})
    a = [ctl.act(_observation([20.0, 5.0], [0.0, 0.0])) for _ in range(4)]
    assert not np.allclose(a[0], a[-1])  # the same observation, another state: another command
    ctl.reset()
    np.testing.assert_array_equal(ctl.act(_observation([20.0, 5.0], [0.0, 0.0])), a[0])


def test_a_section_another_algorithm_reads_is_refused_and_an_included_one_can_be_dropped():
    with pytest.raises(ValueError, match="ppo: acts only with another algorithm, and algorithm is 'sac'"):
        TrainConfig(name="x", algorithm="sac", ppo={"n_steps": 64})
    with pytest.raises(ValueError, match="sac: acts only with another algorithm"):
        TrainConfig(name="x", sac={})
    cfg = load_train_config(ROOT / "configs" / "sac_suite.yaml")
    assert cfg.algorithm == "sac" and cfg.ppo is None and cfg.history == 8
    assert cfg.randomisation == load_train_config(ROOT / "configs" / "ppo_suite.yaml").randomisation


def test_a_tuned_recipe_is_laid_over_the_config_and_a_wrong_one_is_named(tmp_path):
    tuned = tmp_path / "ppo.yaml"
    tuned.write_text(yaml.safe_dump({"kind": "recipe", "algorithm": "ppo", "controller": "ppo",
                                     "params": {"history": 5, "ppo": {"gamma": 0.99}}}))
    cfg = tmp_path / "train.yaml"
    cfg.write_text(f"include: [{ROOT / 'configs' / 'ppo_suite.yaml'}]\nname: t\ntuned: {tuned}\n")
    got = load_train_config(cfg)
    assert got.history == 5 and got.ppo.gamma == 0.99 and got.ppo.learning_rate == 1.0e-3
    tuned.write_text(yaml.safe_dump({"kind": "recipe", "algorithm": "sac", "params": {}}))
    with pytest.raises(ValueError, match="tuned 'sac', and algorithm is 'ppo'"):
        load_train_config(cfg)
    tuned.write_text(yaml.safe_dump({"controller": "ppo", "params": {"kp": 1}}))
    with pytest.raises(ValueError, match="not a learned recipe's pipealign tune output"):
        load_train_config(cfg)


def test_a_learning_curve_scores_the_policy_on_the_tuning_split(tmp_path):
    split = tmp_path / "split.yaml"  # the suite's tuning split, two of its tasks
    split.write_text(f"include: [{ROOT / 'configs' / 'tune_suite.yaml'}]\n"
                     "tuning: {variants: [nominal, latency]}\n")
    cfg = tiny("ppo", history=1, curve={"config": str(split), "every": 256, "scenarios": 2})
    rec = train(cfg, tmp_path / "seed0", seed=0, progress=False)
    points = read_curve(tmp_path / "seed0")
    assert [p["env_steps"] for p in points] == [256, 512]
    assert all(0.0 <= p["score"] <= 1.0 and p["episodes"] == 4 for p in points)  # 2 tasks x 2
    assert rec["final_curve_score"] == points[-1]["score"] and rec["curve_scoring_s"] > 0
    assert rec["training_time_s"] < rec["wall_time_s"]
    # the curve observes the training: without it, the same seed trains the same policy
    train(cfg.model_copy(update={"curve": None}), tmp_path / "bare" / "seed0", seed=0, progress=False)
    with_curve, bare = (load_policy(tmp_path / d / "seed0", "ppo")[0].policy.state_dict()
                        for d in (".", "bare"))
    for name, value in with_curve.items():
        np.testing.assert_array_equal(value.numpy(), bare[name].numpy(), err_msg=name)


def test_a_study_of_a_learned_recipe_writes_a_recipe_a_training_config_reads(tmp_path):
    from pipealign.benchmarks.jobs.learned_tuning import tune_recipe
    from pipealign.benchmarks.spec.config import load_bench_config

    recipe = tiny("ppo", tuning={"budget_steps": 512, "trial_steps": 256, "report_every": 128,
                                 "report_scenarios": 1, "startup_trials": 1, "pruner_startup_trials": 1})
    bench = load_bench_config(ROOT / "configs" / "tune_suite.yaml",
                              ["tuning.scenarios=1", "tuning.variants=[nominal, latency]"])
    out = tmp_path / "tuned" / "ppo.yaml"
    doc = tune_recipe(bench, recipe, "tiny.yaml", tmp_path / "store", out, progress=False)
    s = doc["study"]
    # a trial runs whole rollouts: the suggested n_steps x 2 envs can exceed trial_steps
    assert s["steps_run"] >= 512 and s["trials"] >= 1 and doc["kind"] == "recipe"
    assert set(doc["params"]) == {"history", "ppo"} and doc["params"]["history"] >= 5
    assert s["tuning_split"]["master_seed"] == 1818 and s["wall_time_this_session_s"] > 0
    train_cfg = tmp_path / "t.yaml"
    train_cfg.write_text(yaml.safe_dump({"name": "t", "tuned": str(out), "env": {"sensing": "fast"}}))
    got = load_train_config(train_cfg)
    assert got.history == doc["params"]["history"] and got.ppo.gamma == doc["params"]["ppo"]["gamma"]
    # the same study resumed does nothing more and chooses the same
    again = tune_recipe(bench, recipe, "tiny.yaml", tmp_path / "store", out, progress=False)
    assert again["params"] == doc["params"] and again["study"]["trials"] == s["trials"]


def test_a_trial_is_the_mean_over_its_seeds_and_may_choose_no_history(tmp_path):
    """``tuning.seeds_per_trial``: each trial trains that many seeds and its value is their
    mean (one seed's luck chose before); ``tuning.histories`` may offer 0, the memoryless policy."""
    import optuna

    from pipealign.benchmarks.jobs.learned_tuning import recipe_study_name, tune_recipe
    from pipealign.benchmarks.spec.config import load_bench_config

    recipe = tiny("ppo", tuning={"budget_steps": 256, "trial_steps": 128, "report_every": 10**6,
                                 "report_scenarios": 1, "startup_trials": 1, "pruner_startup_trials": 1,
                                 "seeds_per_trial": 2, "histories": [0, 5]})
    bench = load_bench_config(ROOT / "configs" / "tune_suite.yaml",
                              ["tuning.scenarios=1", "tuning.variants=[nominal]"])
    doc = tune_recipe(bench, recipe, "tiny.yaml", tmp_path / "store", tmp_path / "ppo.yaml", progress=False)
    assert doc["study"]["seeds_per_trial"] == 2 and doc["study"]["histories"] == [0, 5]
    name = recipe_study_name(bench, recipe)
    storage = f"sqlite:///{tmp_path / 'store' / (name + '.db')}"
    trial = optuna.load_study(study_name=name, storage=storage).trials[0]
    values = trial.user_attrs["seed_values"]
    assert len(values) == 2 and trial.value == pytest.approx(np.mean(values), abs=1e-6)
    assert sorted(p.name for p in (tmp_path / "store" / name / "trial0").iterdir()) == ["seed0", "seed1"]
    assert trial.params["history"] in (0, 5) and doc["params"]["history"] in (0, 5)
    with pytest.raises(ValueError, match="histories"):
        tiny("ppo", tuning={"budget_steps": 1, "trial_steps": 1, "histories": [5, 5]})


def test_keep_variants_runs_an_included_configs_tasks_on_the_same_scenarios(tmp_path):
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.benchmarks.spec.scenarios import variant_scenarios

    cfg = tmp_path / "some.yaml"
    cfg.write_text(f"include: [{ROOT / 'configs' / 'suite.yaml'}]\nkeep_variants: [plant-mismatch, latency]\n"
                   "controllers: [{name: pid_pbvs}]\n")
    some, suite = load_bench_config(cfg), load_bench_config(ROOT / "configs" / "suite.yaml")
    assert [v.label for v in some.variants] == ["plant-mismatch", "latency"]
    for label in ("latency", "plant-mismatch"):
        mine = next(v for v in some.variants if v.label == label)
        theirs = next(v for v in suite.variants if v.label == label)
        assert variant_scenarios(some, mine) == variant_scenarios(suite, theirs)
    cfg.write_text(f"include: [{ROOT / 'configs' / 'suite.yaml'}]\nkeep_variants: [latncy]\n")
    with pytest.raises(ValueError, match="keep_variants: no variant 'latncy'"):
        load_bench_config(cfg)


@pytest.mark.parametrize("recipe", ["ppo_suite_history.yaml", "sac_suite.yaml"])
def test_a_studys_first_trial_is_the_recipe_as_it_is(recipe):
    import optuna

    from pipealign.benchmarks.jobs.learned_tuning import recipe_params, recipe_with, suggest_recipe

    r = load_train_config(ROOT / "configs" / recipe)
    study = optuna.create_study(direction="maximize")
    study.enqueue_trial(recipe_params(r))
    got = recipe_with(r, suggest_recipe(study.ask(), r.algorithm))
    section = "sac" if r.algorithm == "sac" else "ppo"
    mine, theirs = getattr(r, section).model_dump(), getattr(got, section).model_dump()
    differ = {k for k in mine if mine[k] != theirs[k]}
    assert got.history == r.history and differ <= {"ent_coef"}  # 0 sits at the log range's floor
    assert section == "sac" or theirs["ent_coef"] <= 1e-8


def test_every_committed_model_folder_holds_the_seeds_its_training_config_names():
    import json

    from pipealign.benchmarks.jobs import reproduce as R

    trains = [a for a in R.Manifest.model_validate(yaml.safe_load(
        (ROOT / "results" / "manifest.yaml").read_text())).artefacts if a.command[0] == "train"]
    assert {"models-ppo_suite_tuned", "models-sac_suite_tuned", "models-ppo_suite_history",
            "models-recurrent_ppo_suite"} <= {a.name for a in trains}
    for art in trains:
        cfg = load_train_config(ROOT / art.command[1])
        given = [int(v) for k, v in zip(art.command, art.command[1:], strict=False) if k == "--seed"]
        for seed in given or cfg.train.seeds:
            run = json.loads((ROOT / art.path / f"seed{seed}" / "run.json").read_text())
            assert run["seed"] == seed and not run["git_dirty"], (art.name, seed)
            assert run.get("algorithm", "ppo") == cfg.algorithm and run.get("history", 0) == cfg.history


def test_keep_best_keeps_the_checkpoint_of_the_curves_best_point(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    from pipealign.benchmarks.jobs import curves

    def parameters(model_zip):  # a zip's bytes carry its save time: compare what it holds
        return {k: v.numpy().copy() for k, v in PPO.load(model_zip, device="cpu").policy.state_dict().items()}

    def same(a, b):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

    split = tmp_path / "split.yaml"
    split.write_text(f"include: [{ROOT / 'configs' / 'tune_suite.yaml'}]\ntuning: {{variants: [nominal]}}\n")
    scripted, seen = iter([0.2, 0.6, 0.6, 0.1]), []  # best at the 2nd and 3rd points: the later is kept

    def score(self, models_dir, training_seed=0):
        scored = Path(models_dir) / "seed0"
        seen.append((parameters(scored / "model.zip"), (scored / "vecnormalize.npz").read_bytes()))
        return next(scripted), [{"score": 0.0, "success": False}]

    monkeypatch.setattr(curves.SplitScore, "score", score)
    cfg = tiny("ppo", curve={"config": str(split), "every": 128, "keep": "best"})
    run = tmp_path / "seed0"
    (run / "curve_best").mkdir(parents=True)  # an interrupted earlier run's leftovers
    (run / "model_last.zip").write_text("stale")
    rec = train(cfg, run, seed=0, progress=False)
    assert [p["env_steps"] for p in read_curve(run)] == [128, 256, 384, 512]
    assert rec["kept"]["env_steps"] == 384 and rec["kept"]["score"] == 0.6
    # the third point's policy and its normalisation; the last point scored the last policy
    assert same(parameters(run / "model.zip"), seen[2][0])
    assert (run / "vecnormalize.npz").read_bytes() == seen[2][1]
    assert same(parameters(run / "model_last.zip"), seen[3][0]) and not same(seen[3][0], seen[2][0])
    assert (run / "vecnormalize_last.npz").is_file() and not list(run.glob("*.pkl"))
    assert not (run / "curve_best").exists() and not list(run.glob("curve_models/*"))
    load_policy(run, "ppo")  # the kept model and its normalisation load as a controller's
    with pytest.raises(ValueError, match="keep: best"):
        train(cfg, run, seed=0, progress=False, resume=run / "model_last.zip")


def test_a_resumed_runs_curve_starts_past_the_resumed_steps(tmp_path, monkeypatch):
    """Counting from 0, a run resumed at N steps scored the same model once for each multiple
    of ``every`` below N (sixteen copies of the 8M point in a 12M run resumed at 8M)."""
    from pipealign.benchmarks.jobs import curves

    monkeypatch.setattr(curves.SplitScore, "score",
                        lambda self, models_dir, training_seed=0: (0.5, [{"score": 0.5, "success": False}]))
    split = tmp_path / "split.yaml"
    split.write_text(f"include: [{ROOT / 'configs' / 'tune_suite.yaml'}]\ntuning: {{variants: [nominal]}}\n")
    cfg = tiny("ppo", curve={"config": str(split), "every": 128})
    first = cfg.model_copy(update={"train": cfg.train.model_copy(update={"total_timesteps": 256})})
    train(first, tmp_path / "a", seed=0, progress=False)
    assert [p["env_steps"] for p in read_curve(tmp_path / "a")] == [128, 256]
    train(cfg, tmp_path / "b", seed=0, progress=False, resume=tmp_path / "a" / "model.zip")
    assert [p["env_steps"] for p in read_curve(tmp_path / "b")] == [384, 512]


def test_the_leaderboards_budget_table_gives_a_learned_entry_its_study_and_its_final_training():
    from pipealign.benchmarks.reports.report import tuning_budgets
    from pipealign.benchmarks.spec.config import load_bench_config

    rows = {b["entry"]: b for b in tuning_budgets(load_bench_config(ROOT / "configs" / "suite.yaml"))}
    study = yaml.safe_load((ROOT / "configs" / "tuned" / "suite" / "sac.yaml").read_text())["study"]
    sac = rows["sac.suite-tuned"]
    assert sac["tuned_file"] == "tuned/suite/sac.yaml" and sac["steps_budget"] == study["budget_steps"]
    assert sac["trials"] == study["trials_complete"] + study["trials_pruned"]
    assert sac["final_training"].startswith("5 x ") and rows["ppo.settle-8m-noent"]["trials"] == "-"
    assert re.match(r"5 x 8,011,776 steps", rows["ppo.settle-8m-noent"]["final_training"])
    assert "final_training" not in rows["mpc.tuned"]  # a classical entry has no training


@pytest.mark.parametrize("tuned", ["ppo", "sac"])
def test_the_committed_learned_studies_keep_their_names(tuned):
    """A study's name is its identity (a resumed study must find it): fields added to the
    training config since, at the values that train as before, leave it as committed."""
    import yaml

    from pipealign.benchmarks.jobs.learned_tuning import recipe_study_name
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.benchmarks.spec.train_config import load_train_config

    root = Path(__file__).resolve().parents[1]
    doc = yaml.safe_load((root / "configs" / "tuned" / "suite" / f"{tuned}.yaml").read_text())
    bench = load_bench_config(root / "configs" / f"{doc['study']['config']}.yaml")
    recipe = load_train_config(root / doc["recipe"])
    assert recipe_study_name(bench, recipe) == doc["study"]["name"]


def test_every_seed_of_one_train_records_the_code_its_process_loaded(tmp_path, monkeypatch):
    """The provenance is taken once, as the process starts: a later seed runs the code loaded
    then, so a tree edited while the first seed trains does not make the second claim it."""
    from pipealign.benchmarks.running import provenance as P
    from pipealign.cli import main

    real, taken = P.provenance, []

    def counted(argv, torch=True):
        taken.append(argv)
        return {**real(argv, torch), "git_commit": f"loaded-{len(taken)}"}

    monkeypatch.setattr(P, "provenance", counted)
    recipe = tmp_path / "tiny.yaml"
    recipe.write_text(yaml.safe_dump(tiny("ppo").model_dump(mode="json", exclude_unset=True)))
    assert main(["train", str(recipe), "--seed", "0", "--seed", "1", "--out", str(tmp_path / "run"),
                 "--no-progress"]) == 0
    commits = {json.loads((tmp_path / "run" / f"seed{s}" / "run.json").read_text())["git_commit"]
               for s in (0, 1)}
    assert len(taken) == 1 and commits == {"loaded-1"}


def test_a_sac_recipe_can_train_on_the_reward_as_it_is(tmp_path):
    """``sac.norm_reward: false`` (the scale pilot): the training env passes the reward through
    unscaled, the saved normalisation says so, and the model acts as a controller."""
    from pipealign.controllers.ppo import read_normalisation

    doc = tiny("sac").model_dump(mode="json")
    doc["sac"]["norm_reward"] = False
    train(TrainConfig.model_validate(doc), tmp_path / "seed0", seed=0, progress=False)
    norm = read_normalisation(tmp_path / "seed0" / "vecnormalize.npz")
    assert not norm.norm_reward and not norm.norm_obs
    env = PipeAlignEnv(sensing="fast", resolution=640)
    ctl = make_controller("sac", env.rig_model(), {"models_dir": str(tmp_path)})
    assert ctl.act(_observation([30.0, -12.0], [0.0, 0.0])).shape == (2,)
    on = tiny("sac")
    assert on.sac.norm_reward and "norm_reward" not in on.model_dump()["sac"]
