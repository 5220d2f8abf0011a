"""RL training on the suite's conditions: the training families against the tuning split they
stand for, their envs and shares of the training envs, and the control period as an input."""

from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.jobs.family_envs import family_env, family_groups
from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv, ConcatVecEnv
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.benchmarks.spec.train_config import load_train_config
from pipealign.controllers.ppo_features import (
    FeatureHistory,
    PolicyInterface,
    batch_features,
    has_period,
    history_of,
    mirror,
    policy_features,
)
from pipealign.envs.world.conditions import TrainingRandomisation, training_scenario

REPO = Path(__file__).resolve().parents[1]
#: The recipes that train on the suite's families.
FAMILY_RECIPES = ["configs/ppo_suite_fast.yaml", "configs/sac_suite_fast.yaml"]


def _recipe(path, overrides=()):
    return load_train_config(REPO / path, list(overrides))


@pytest.fixture(scope="module")
def tuning():
    cfg = load_bench_config(REPO / "configs/tune_suite.yaml")
    return cfg, {v.label: v for v in cfg.variants if v.label in cfg.tuning.variants}


@pytest.mark.parametrize("recipe", FAMILY_RECIPES)
def test_families_are_the_tuning_splits_tasks_as_it_draws_them(recipe, tuning):
    """Family by family, the training recipe's env overrides, conditions (all but their seed)
    and band equal the tuning split's task: a range that drifts in either config fails here."""
    split, variants = tuning
    cfg = _recipe(recipe)
    families = {f.label: f for f in cfg.randomisation.families}
    assert set(families) == set(variants), "a scored task without its training family, or the reverse"
    for label, v in variants.items():
        f = families[label]
        want = {k: x for k, x in v.env.items() if k not in ("horizon_steps", "sensing", "resolution")}
        assert {k: x for k, x in f.env.items() if k != "horizon_steps"} == want, label
        ours = None if f.conditions is None else f.conditions.model_dump(exclude={"seed"})
        theirs = None if v.conditions is None else v.conditions.model_dump(exclude={"seed"})
        assert ours == theirs, label
        assert f.band_mm == v.band_mm, label
    # the base draws cover the split's base scenarios: offsets and steps at least as far
    assert cfg.randomisation.radius_mm >= split.scenarios.radius_mm
    assert cfg.randomisation.step_radius_mm >= split.scenarios.step_radius_mm


@pytest.mark.parametrize("recipe", FAMILY_RECIPES)
def test_training_never_draws_the_suites_or_the_tuning_splits_streams(recipe, tuning):
    split, _ = tuning
    suite = load_bench_config(REPO / "configs/suite.yaml")
    cfg = _recipe(recipe)
    taken = {suite.scenarios.master_seed, split.tuning.master_seed}
    assert cfg.split.train_seed not in taken and cfg.split.eval_seed not in taken


def test_a_familys_env_is_its_task_at_the_recipes_episode_length():
    cfg = _recipe("configs/ppo_suite_fast.yaml")
    by = {f.label: f for f in cfg.randomisation.families}
    _, dt, steps, _ = cfg.env.plant()
    low = family_env(cfg, by["low-rate"])
    assert low.plant()[1] == 0.08 and low.plant()[2] * 0.08 == pytest.approx(steps * dt)
    heavy = family_env(cfg, by["heavy-pipe"]).plant()[0]
    assert (heavy.tau_s, heavy.accel_limit_mm_s2) == (1.5, 150.0)
    assert family_env(cfg, by["precision"]).reward.band_mm == 0.2  # the settle reward's band
    measured = _recipe("configs/ppo_suite_fast.yaml", ["env.reward={}"])
    assert family_env(measured, by["precision"]).reward.bonus_band_mm == 0.2
    assert family_env(cfg, by["nominal"]) == cfg.env


def test_every_family_has_its_share_of_the_training_envs():
    cfg = _recipe("configs/ppo_suite_fast.yaml", ["train.n_envs=48"])
    groups = family_groups(cfg)
    assert sum(g.n_envs for g in groups) == 48
    assert [g.first for g in groups] == list(np.cumsum([0] + [g.n_envs for g in groups])[:-1])
    for g in groups:
        assert g.n_envs == 48 * len(g.families) // 12  # 4 envs a family
    # One group per env config: the plant deviations step batched beside the nominal plant.
    assert [[f.label for f in g.families] for g in groups] == [
        ["nominal", "plant-mismatch", "vibration", "ramp", "latency", "actuator", "sensing",
         "large-offsets", "hard-rig"], ["heavy-pipe"], ["low-rate"], ["precision"]]
    with pytest.raises(ValueError, match="train.n_envs"):
        family_groups(_recipe("configs/ppo_suite_fast.yaml", ["train.n_envs=3"]))


def test_the_stream_draws_every_family_with_its_conditions():
    cfg = _recipe("configs/ppo_suite_fast.yaml")
    spec = cfg.randomisation
    plants = vibrations = 0
    for i in range(240):
        sc = training_scenario(spec, 1, i, 6.0)
        plants += sc.plant is not None
        freqs = [d.frequency_hz for d in sc.disturbances if hasattr(d, "frequency_hz")]
        vibrations += bool(freqs)
        assert all(0.2 <= f <= 4.0 for f in freqs)
    # 4 of 12 families deviate the plant (the heavy pipe's time constant among them), 1 vibrates
    assert 240 * 4 / 12 * 0.7 < plants < 240 * 4 / 12 * 1.3
    assert 240 / 12 * 0.5 < vibrations < 240 / 12 * 1.5
    assert training_scenario(spec, 1, 7, 6.0) == training_scenario(spec, 1, 7, 6.0)


def test_recipes_refuse_families_they_cannot_build():
    with pytest.raises(ValueError, match="vec_env"):
        _recipe("configs/ppo_suite_fast.yaml", ["train.vec_env=dummy"])
    with pytest.raises(ValueError, match="not both"):
        TrainingRandomisation(conditions=[{"seed": 1}], families=[{"label": "nominal"}])
    with pytest.raises(ValueError, match="repeated"):
        TrainingRandomisation(families=[{"label": "nominal"}, {"label": "nominal"}])
    with pytest.raises(ValueError, match="families.low-rate.env"):
        family_env(_recipe("configs/ppo_suite_fast.yaml"),
                   TrainingRandomisation(families=[{"label": "low-rate", "env": {"dt_s": -1}}]).families[0])


def test_the_control_period_is_an_opt_in_input_the_input_size_tells():
    for k in (0, 5, 8):
        assert history_of(8 * (k + 1)) == k and not has_period(8 * (k + 1))
        assert history_of(8 * (k + 1) + 1) == k and has_period(8 * (k + 1) + 1)
        assert mirror(8 * (k + 1) + 1) == mirror(8 * (k + 1)) + (1.0,)
    with pytest.raises(ValueError):
        history_of(8 * 2 + 2)
    obs = {"centre_mm": np.array([3.0, -40.0]), "previous_command": np.array([10.0, 0.0]),
           "valid": np.array([1]), "age_steps": np.array([2.0])}
    plain = FeatureHistory(2).push(policy_features(obs, 100.0))
    timed = FeatureHistory.for_inputs(8 * 3 + 1, 0.08).push(policy_features(obs, 100.0))
    assert timed.shape == (1, 25) and np.array_equal(timed[:, :24], plain)
    assert timed[0, -1] == np.float32(0.8)
    assert FeatureHistory.for_inputs(24, 0.08).push(policy_features(obs, 100.0)).shape == (1, 24)
    with pytest.raises(ValueError, match="period_s"):
        FeatureHistory(0, period_s=0.0)


def test_batched_features_are_the_single_envs_row_by_row():
    rng = np.random.default_rng(0)
    n = 37
    obs = {"centre_mm": rng.normal(0, 80, (n, 2)).astype(np.float32),
           "previous_command": rng.uniform(-100, 100, (n, 2)).astype(np.float32),
           "valid": rng.integers(0, 2, (n, 1)).astype(np.int8),
           "age_steps": rng.integers(0, 40, (n, 1)).astype(np.float32)}
    rows = np.stack([policy_features({k: v[i] for k, v in obs.items()}, 100.0) for i in range(n)])
    assert np.array_equal(batch_features(obs, 100.0), rows)


def test_families_step_as_one_vec_env_each_row_told_its_period():
    """The families' env end to end (batched groups and the single envs of the plant ones):
    one observation row per sub-env, the 80 ms family's rows with their period."""
    from pipealign.benchmarks.jobs.training import training_envs

    cfg = _recipe("configs/ppo_suite_fast.yaml", ["train.n_envs=12"])
    venv = training_envs(cfg)
    try:
        obs = venv.reset()
        assert obs.shape == (12, 8 * 6 + 1)
        periods = {f.label: round(float(obs[g.first, -1]), 3)
                   for g in family_groups(cfg) for f in g.families}
        assert periods["low-rate"] == 0.8 and periods["nominal"] == periods["heavy-pipe"] == 0.2
        for _ in range(3):
            obs, rewards, dones, infos = venv.step(np.zeros((12, 2), np.float32))
        assert obs.shape == (12, 49) and rewards.shape == (12,) and len(infos) == 12
    finally:
        venv.close()


def test_concat_vec_env_refuses_parts_of_other_spaces():
    from pipealign.envs.vector_env import PipeAlignVectorEnv

    a = BatchedPolicyVecEnv(PipeAlignVectorEnv(1, sensing="fast", autoreset_mode="same-step"), 0)
    b = BatchedPolicyVecEnv(PipeAlignVectorEnv(1, sensing="fast", autoreset_mode="same-step"), 1)
    with pytest.raises(ValueError, match="same observation"):
        ConcatVecEnv([a, b])


def test_policy_interface_takes_the_period_of_its_env():
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    env = PipeAlignEnv(sensing="fast", dt_s=0.08, horizon_steps=5)
    wrapped = PolicyInterface(env, env.rig_model().speed_limit, 1, env.dt)
    obs, _ = wrapped.reset(seed=0)
    assert wrapped.observation_space.shape == (17,) and obs[-1] == np.float32(0.8)
