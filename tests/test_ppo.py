"""The PPO baseline: training smoke test, the shipped model, the train/eval split, bad input."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.jobs.training import ScenarioStream, evaluation_env, train, training_envs
from pipealign.benchmarks.running.provenance import provenance
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.controllers import make_controller
from pipealign.controllers.ppo import PPOController, check_model_dir, policy_features
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.world.scenario import Randomisation, randomised_scenario

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "results" / "models" / "ppo"


def tiny_config(**train) -> TrainConfig:
    return TrainConfig.model_validate({
        "name": "tiny",
        "env": {"sensing": "fast", "resolution": 640, "horizon_steps": 64},
        "ppo": {"n_steps": 128, "batch_size": 64, "n_epochs": 2},
        "train": {"total_timesteps": 1024, "n_envs": 2, "vec_env": "dummy", "eval_freq": 256,
                  "checkpoint_freq": 256, **train},
        "split": {"eval_episodes": 2}})


def test_training_smoke_writes_a_model_that_reloads_and_learns(tmp_path):
    cfg = tiny_config()
    rec = train(cfg, tmp_path / "seed3", seed=3, progress=False)
    run = tmp_path / "seed3"
    assert rec["env_steps"] == 1024 and rec["steps_per_s"] > 0
    for name in ("model.zip", "vecnormalize.npz", "config.json", "run.json", "training_curve.png",
                 "eval/evaluations.npz", "checkpoints/ppo_256_steps.zip",
                 "checkpoints/ppo_vecnormalize_256_steps.npz"):
        assert (run / name).is_file(), name
    with open(run / "progress.csv") as f:
        losses = [float(r["train/loss"]) for r in csv.DictReader(f) if r.get("train/loss")]
    assert len(losses) >= 2 and len(set(losses)) > 1  # the optimiser moved
    assert json.loads((run / "run.json").read_text())["seed"] == 3
    env = PipeAlignEnv(resolution=640, sensing="fast")
    ctl = make_controller("ppo", env.rig_model(), {"models_dir": str(tmp_path), "training_seed": 3})
    obs, _ = env.reset(seed=0)
    u = ctl.act(obs)
    assert u.shape == (2,) and np.all(np.abs(u) <= env.rig_model().speed_limit + 1e-9)
    # The actor is odd in offset and command: the mirrored rig gets the mirrored command, and
    # the pipe at rest on the axis gets none (no bias, so no steady-state error).
    x = {"centre_mm": np.array([37.0, -12.0]), "previous_command": np.array([20.0, -5.0]),
         "valid": np.array([1]), "age_steps": np.array([0.0])}
    mirrored = {**x, "centre_mm": -x["centre_mm"], "previous_command": -x["previous_command"]}
    np.testing.assert_allclose(ctl.act(mirrored), -ctl.act(x), atol=1e-5)
    rest = {**x, "centre_mm": np.zeros(2), "previous_command": np.zeros(2)}
    np.testing.assert_allclose(ctl.act(rest), 0.0, atol=1e-9)


def test_training_resumes_from_a_checkpoint(tmp_path):
    cfg = tiny_config(total_timesteps=768)
    train(tiny_config(), tmp_path / "a", seed=0, progress=False)
    rec = train(cfg, tmp_path / "b", seed=0, progress=False,
                resume=tmp_path / "a" / "checkpoints" / "ppo_512_steps.zip")
    assert rec["total_timesteps"] == 768 and rec["env_steps"] == 256
    with pytest.raises(ValueError, match="not found"):
        train(cfg, tmp_path / "c", seed=0, progress=False, resume=tmp_path / "nope.zip")
    # the resuming config's hyperparameters act, not the checkpoint's
    from stable_baselines3 import PPO

    slower = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"learning_rate": 1e-5, "n_epochs": 1})})
    train(slower, tmp_path / "d", seed=0, progress=False,
          resume=tmp_path / "a" / "checkpoints" / "ppo_512_steps.zip")
    resumed = PPO.load(tmp_path / "d" / "model.zip", device="cpu")
    assert resumed.learning_rate == 1e-5 and resumed.n_epochs == 1
    assert resumed.policy.optimizer.param_groups[0]["lr"] == 1e-5


def test_a_config_that_resumes_each_seed_goes_on_from_that_seeds_model(tmp_path, capsys):
    """``train.resume_from`` (the 12M recipe's way of going on from the committed 8M models):
    every seed from its own model, each missing one named before any seed trains."""
    import yaml

    from pipealign.cli import main

    base = tiny_config(total_timesteps=512).model_dump(mode="json")
    for seed in (0, 1):
        train(TrainConfig.model_validate(base), tmp_path / "a" / f"seed{seed}", seed=seed, progress=False)
    doc = {**base, "train": {**base["train"], "total_timesteps": 768, "seeds": [0, 1],
                             "resume_from": str(tmp_path / "a" / "seed{seed}" / "model.zip")}}
    (tmp_path / "on.yaml").write_text(yaml.safe_dump(doc))
    assert main(["train", str(tmp_path / "on.yaml"), "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    for seed in (0, 1):
        rec = json.loads((tmp_path / "b" / f"seed{seed}" / "run.json").read_text())
        assert rec["resumed_from"] == str(tmp_path / "a" / f"seed{seed}" / "model.zip")
        assert rec["total_timesteps"] == 768 and rec["env_steps"] == 256
    (tmp_path / "a" / "seed1" / "model.zip").unlink()
    capsys.readouterr()
    assert main(["train", str(tmp_path / "on.yaml"), "--out", str(tmp_path / "c"), "--no-progress"]) != 0
    err = capsys.readouterr().err
    assert "train.resume_from" in err and "seed1" in err and not (tmp_path / "c" / "seed0").exists()
    with pytest.raises(ValueError, match="with {seed}"):
        tiny_config(resume_from=str(tmp_path / "a" / "seed0" / "model.zip"))
    with pytest.raises(ValueError, match="no other braces"):
        tiny_config(resume_from="runs/{run}/seed{seed}/model.zip")
    for bad, why in (({"algorithm": "sac", "ppo": None}, "replay buffer"),
                     ({"curve": {"config": "configs/tune_suite.yaml", "keep": "best"}}, "keep: best")):
        with pytest.raises(ValueError, match=f"train.resume_from: .*{why}"):
            resuming = {**base["train"], "resume_from": "m/{seed}.zip"}
            TrainConfig.model_validate({**base, **bad, "train": resuming})
    # a run that starts anew dumps as before the key existed
    assert "resume_from" not in tiny_config().model_dump()["train"]


@pytest.mark.skipif(not (SHIPPED / "seed0" / "model.zip").is_file(), reason="no shipped model")
def test_shipped_model_acts_deterministically():
    env = PipeAlignEnv(resolution=640, sensing="fast")
    a = make_controller("ppo", env.rig_model(), {})
    b = make_controller("ppo", env.rig_model(), {})
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        ua, ub = a.act(obs), b.act(obs)
        assert np.array_equal(ua, ub) and np.array_equal(ua, a.act(obs))
        obs, *_ = env.step(ua)
    # Off to the left and below: the policy drives the pipe right and up.
    x = {"centre_mm": np.array([-200.0, -150.0]), "previous_command": np.zeros(2),
         "valid": np.array([1]), "age_steps": np.array([0.0])}
    u = a.act(x)
    assert u[0] > 10 and u[1] > 10
    for seed in (0, 1, 2):
        size = sum(p.stat().st_size for p in (SHIPPED / f"seed{seed}").iterdir())
        assert size < 1_000_000


def test_the_policys_deterministic_action_is_sb3s_distribution_mode():
    import torch

    from pipealign.controllers.ppo import load_policy

    policy = load_policy(SHIPPED / "seed0")[0].policy
    x = torch.from_numpy(np.random.default_rng(3).normal(0, 3, (200, 1, 8)).astype(np.float32))
    m = policy.mlp_extractor
    with torch.no_grad():
        for row in x:  # one observation at a time, as the controller acts (a batch rounds otherwise)
            fast = policy._predict(row, deterministic=True)
            assert torch.equal(fast, policy.get_distribution(row).get_actions(deterministic=True))
            # ... and the actor through nn.Module's own calls
            assert torch.equal(fast, policy.action_net(m.policy_net(row) - m.policy_net(row * m.mirror)))
        assert policy._predict(x[:4, 0], deterministic=False).shape == (4, 2)  # sampling: SB3's


def test_a_model_loaded_to_act_holds_sb3s_network_without_its_optimizer():
    """``load_policy`` puts ``ActingOnlyOptimizer`` in the place of Adam, so that a benchmark
    worker never imports ``torch._dynamo`` (1.5-1.8 s); the network and its actions are SB3's
    own load's, to the bit, for each algorithm the suite plays."""
    import subprocess
    import sys

    import torch

    from pipealign.controllers.ppo import ActingOnlyOptimizer, algorithm_class, load_policy

    models = ROOT / "results" / "models"
    for folder, algorithm in ((SHIPPED / "seed0", "ppo"), (models / "ppo_residual" / "seed0", "ppo"),
                              (models / "sac_suite_tuned" / "seed0", "sac")):
        model = load_policy(folder, algorithm)[0]
        sb3 = algorithm_class(algorithm).load(folder / "model.zip", device="cpu")
        ours, theirs = model.policy.state_dict(), sb3.policy.state_dict()
        assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)
        x = np.random.default_rng(1).normal(0, 2, (16, *model.observation_space.shape)).astype(np.float32)
        assert np.array_equal(model.predict(x, deterministic=True)[0], sb3.predict(x, deterministic=True)[0])
        optimizers = [getattr(model.policy, "optimizer", None), *(getattr(getattr(model.policy, n, None),
                      "optimizer", None) for n in ("actor", "critic"))]
        assert all(o is None or isinstance(o, ActingOnlyOptimizer) for o in optimizers)
    probe = ("import sys; from pathlib import Path; from pipealign.controllers.ppo import load_policy; "
             f"load_policy(Path({str(SHIPPED / 'seed0')!r})); print('torch._dynamo' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_train_and_eval_scenarios_are_disjoint():
    cfg = tiny_config(n_envs=4)
    spec, h = cfg.randomisation, 12.0
    train_ids = {(s.noise_seed, s.plant_seed, s.initial_offset_mm) for s in
                 (randomised_scenario(spec, cfg.split.train_seed, k, h) for k in range(4000))}
    evals = [randomised_scenario(spec, cfg.split.eval_seed, k, h) for k in range(cfg.split.eval_episodes)]
    assert not train_ids & {(s.noise_seed, s.plant_seed, s.initial_offset_mm) for s in evals}
    # The envs really use those streams: env i plays scenarios i, i + n, ...
    venv, ev = training_envs(cfg), evaluation_env(cfg)
    streams = [e.env.env for e in venv.envs]
    assert all(isinstance(s, ScenarioStream) for s in streams)
    assert [s.scenario(1).id for s in streams] == [f"rand1-{4 + i:07d}" for i in range(4)]
    assert ev.venv.envs[0].env.scenario(2).id == "rand2-0000000"  # cycles its 2 scenarios
    with pytest.raises(ValueError, match="split.eval_seed"):
        TrainConfig.model_validate({"name": "x", "split": {"train_seed": 5, "eval_seed": 5}})


def test_randomisation_draws_every_kind():
    spec = Randomisation(calibration_probability=0.5)
    scs = [randomised_scenario(spec, 9, k, 12.0) for k in range(300)]
    kinds = {d.kind for s in scs for d in s.disturbances} | {f.kind for s in scs for f in s.faults}
    assert {"step", "ramp", "extra_latency", "misalignment"} <= kinds
    scales = [s.noise_scale for s in scs]
    assert 0.5 <= min(scales) < 0.6 and 1.9 < max(scales) <= 2.0
    assert randomised_scenario(spec, 9, 17, 12.0) == scs[17]  # a pure function of (seed, index)


def test_policy_features_see_the_last_millimetre():
    obs = {"centre_mm": np.array([1.0, -0.5]), "previous_command": np.array([50.0, 0.0]),
           "valid": np.array([1]), "age_steps": np.array([3.0])}
    f = policy_features(obs, 100.0)
    assert f.shape == (8,) and f.dtype == np.float32
    assert f[2] == pytest.approx(np.tanh(0.5)) and f[4] == pytest.approx(0.5)


def test_missing_or_bad_model_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="model.zip not found"):
        check_model_dir(tmp_path)
    (tmp_path / "seed0").mkdir()
    (tmp_path / "seed0" / "model.zip").write_bytes(b"not a zip")
    (tmp_path / "seed0" / "vecnormalize.pkl").write_bytes(b"nor a pickle")
    env = PipeAlignEnv(resolution=640, sensing="fast")
    with pytest.raises(ValueError, match="cannot load"):
        PPOController(env.rig_model(), {"models_dir": str(tmp_path)})
    bench = tmp_path / "b.yaml"
    bench.write_text(f"controllers:\n  - {{name: ppo, config: {{models_dir: {tmp_path / 'none'}}}, "
                     "training_seeds: [0, 1]}\n")
    # A models folder not there at all: named, with how to get one (a checkout, or training).
    with pytest.raises(ValueError, match=r"controllers\.0\.config: models_dir .*none: no such "
                       r"folder.*checkout of the repository.*pipealign train"):
        load_bench_config(bench)
    bench.write_text("controllers:\n  - {name: pid_pbvs, training_seeds: [0, 1]}\n")
    with pytest.raises(ValueError, match="not a trained controller"):
        load_bench_config(bench)


def test_train_config_errors_name_the_field(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("ppo: {learning_rate: -1}\ntrain: {n_envz: 3}\n")
    with pytest.raises(ValueError) as exc:
        load_train_config(path)
    assert "ppo.learning_rate" in str(exc.value) and "train.n_envz: unknown key" in str(exc.value)


@pytest.mark.skipif(not (SHIPPED / "seed2" / "model.zip").is_file(), reason="no shipped model")
def test_bench_runs_every_training_seed_and_reports_their_spread(tmp_path):
    from pipealign.benchmarks.reports import report
    from pipealign.benchmarks.running import runner

    path = tmp_path / "b.yaml"
    path.write_text("""
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 200}
scenarios: {kind: random, n: 2, master_seed: 5, radius_mm: 100, step_radius_mm: 50}
controllers:
  - {name: pid_pbvs}
  - {name: ppo, training_seeds: [0, 1, 2]}
  - {name: time_optimal_oracle}
run: {workers: 1, baseline: pid_pbvs, bootstrap_samples: 200}
""")
    cfg = load_bench_config(path)
    results = runner.run(cfg, tmp_path / "store", progress=False)
    assert sorted({k[3] for k in results if k[1] == "ppo"}) == [0, 1, 2] and len(results) == 10
    paths = [results[k]["arrays"]["command_mm_s"] for k in sorted(results) if k[1] == "ppo"]
    assert not np.array_equal(paths[0], paths[1])  # each seed's own model, stored apart
    assert len(list((tmp_path / "store").rglob("seed2/*.npz"))) == 2
    oracle = next(r for k, r in results.items() if k[1] == "time_optimal_oracle")
    assert oracle["ok"] and not oracle["arrays"]["valid"].any()  # the oracle never sensed
    rows, summary = report.write_outputs(tmp_path / "out", cfg, results, {}, "h", provenance(["test"]))
    assert sorted(r["training_seed"] for r in rows if r["controller"] == "ppo") == [0, 0, 1, 1, 2, 2]
    ppo = next(s for s in summary if s["controller"] == "ppo")
    assert ppo["training_seeds"] == 3 and ppo["episodes"] == 6
    assert np.isfinite(ppo["success_rate_seed_sd"])
    with np.load(tmp_path / "out" / "trajectories.npz") as z:
        assert {n.split("/")[2] for n in z.files if n.startswith("ppo/")} == {"0", "1", "2"}


@pytest.mark.parametrize("models, preset", [("ppo_fast", "lunette"), ("ppo_suite", "lunette"),
                                            ("ppo_seed", "seed")])
def test_committed_policies_align_the_paper_scenario(models, preset):
    """Each committed set of models brings the pipe within the 1 mm band by each segment's end
    of the paper's scenario on its rig (fast sensing; benchmarks grade them on images)."""
    env = PipeAlignEnv(preset=preset, resolution=640, sensing="fast")
    sc = env.cfg.paper_scenario()
    half = env.horizon // 2
    for seed in (0, 1, 2):
        ctl = make_controller("ppo", env.rig_model(), {"models_dir": f"results/models/{models}",
                                                        "training_seed": seed})
        obs, info = env.reset(options={"scenario": sc})
        errors = []
        for _ in range(env.horizon):
            obs, _, term, trunc, info = env.step(ctl.act(obs))
            errors.append(np.hypot(*info["true_centre_mm"]))
            assert not term
        before_step = errors[half - 2]  # the last step before the jump at mid-episode
        assert before_step < 1.0 and errors[-1] < 1.0, (models, seed, before_step, errors[-1])
