"""Ablation recipes that repeat another's keys (an include cannot take a reward out) stay that
recipe but for what they ablate."""

import json
from pathlib import Path

from pipealign.benchmarks.spec.train_config import load_train_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def _flat(doc, prefix=""):
    if isinstance(doc, dict):
        return {k: v for key, value in doc.items() for k, v in _flat(value, f"{prefix}{key}.").items()}
    return {prefix.rstrip("."): doc}


def test_the_reward_row_differs_from_ppo_suite_fast_in_the_reward_and_its_discount_only():
    fast = _flat(load_train_config(CONFIGS / "ppo_suite_fast.yaml").model_dump())
    measured_cfg = load_train_config(CONFIGS / "ppo_suite_fast_measured.yaml")
    measured = _flat(measured_cfg.model_dump())
    differing = {k for k in fast.keys() | measured.keys() if fast.get(k) != measured.get(k)}
    assert {k for k in differing if not k.startswith("env.reward.")} == {"ppo.gamma", "name", "train.seeds"}
    assert measured_cfg.env.reward.kind == "measured" and measured_cfg.ppo.gamma == 0.98
    assert len(measured_cfg.train.seeds) == 3


def test_the_conditions_row_is_ppo_settle_on_the_old_distribution():
    settle = _flat(load_train_config(CONFIGS / "ppo_suite_settle.yaml").model_dump())
    old_cfg = load_train_config(CONFIGS / "ppo_suite_settle_old_conditions.yaml")
    old = _flat(old_cfg.model_dump())
    differing = {k for k in settle.keys() | old.keys() if settle.get(k) != old.get(k)}
    assert differing == {"randomisation.families", "randomisation.conditions", "name", "train.seeds"}
    memoryless = load_train_config(CONFIGS / "ppo_suite.yaml")
    assert old_cfg.randomisation.conditions == memoryless.randomisation.conditions
    assert old_cfg.randomisation.families == []


def test_the_squashing_row_is_the_tuned_sac_with_plain_tanh():
    tuned = _flat(load_train_config(CONFIGS / "sac_suite_tuned.yaml").model_dump())
    tanh_cfg = load_train_config(CONFIGS / "sac_suite_tuned_tanh.yaml")
    tanh = _flat(tanh_cfg.model_dump())
    differing = {k for k in tuned.keys() | tanh.keys() if tuned.get(k) != tanh.get(k)}
    assert differing == {"sac.squashing", "name", "train.seeds"} and tanh_cfg.sac.squashing == "tanh"


def test_the_budget_row_is_ppo_settle_with_twice_the_steps():
    settle_cfg = load_train_config(CONFIGS / "ppo_suite_settle.yaml")
    long_cfg = load_train_config(CONFIGS / "ppo_suite_settle_8m.yaml")
    settle, long = _flat(settle_cfg.model_dump()), _flat(long_cfg.model_dump())
    differing = {k for k in settle.keys() | long.keys() if settle.get(k) != long.get(k)}
    assert differing == {"train.total_timesteps", "name"}
    assert long_cfg.train.total_timesteps == 2 * settle_cfg.train.total_timesteps
    # A constant rate: the first half of each seed's run is ppo.settle's own.
    assert long_cfg.ppo.lr_schedule == "constant"


def test_the_decay_row_is_the_budget_row_with_a_linear_rate():
    long = _flat(load_train_config(CONFIGS / "ppo_suite_settle_8m.yaml").model_dump())
    linear = _flat(load_train_config(CONFIGS / "ppo_suite_settle_8m_linear.yaml").model_dump())
    differing = {k for k in long.keys() | linear.keys() if long.get(k) != linear.get(k)}
    assert differing == {"ppo.lr_schedule", "name"} and linear["ppo.lr_schedule"] == "linear"


def test_the_noise_row_is_the_budget_row_without_the_entropy_bonus():
    long = _flat(load_train_config(CONFIGS / "ppo_suite_settle_8m.yaml").model_dump())
    noent = _flat(load_train_config(CONFIGS / "ppo_suite_settle_8m_noent.yaml").model_dump())
    differing = {k for k in long.keys() | noent.keys() if long.get(k) != noent.get(k)}
    assert differing == {"ppo.ent_coef", "name"}
    assert long["ppo.ent_coef"] > 0 and noent["ppo.ent_coef"] == 0


def test_the_12m_recipe_is_the_8m_noent_recipe_run_on_from_its_committed_models():
    noent = _flat(load_train_config(CONFIGS / "ppo_suite_settle_8m_noent.yaml").model_dump())
    cfg = load_train_config(CONFIGS / "ppo_suite_settle_12m_noent.yaml")
    longer = _flat(cfg.model_dump())
    differing = {k for k in noent.keys() | longer.keys() if noent.get(k) != longer.get(k)}
    assert differing == {"train.total_timesteps", "train.resume_from", "name"}
    assert longer["train.total_timesteps"] > noent["train.total_timesteps"]
    for seed in cfg.train.seeds:  # each seed's own committed 8M model, at the 8M run's end
        model = cfg.train.resumed(seed)
        assert model == Path("results/models/ppo_suite_settle_8m_noent") / f"seed{seed}" / "model.zip"
        rec = json.loads((ROOT / model.parent / "run.json").read_text())
        assert rec["total_timesteps"] >= noent["train.total_timesteps"] and rec["seed"] == seed


def test_the_low_rate_recipe_is_the_12m_recipe_at_a_lower_rate():
    longer = _flat(load_train_config(CONFIGS / "ppo_suite_settle_12m_noent.yaml").model_dump())
    slower = _flat(load_train_config(CONFIGS / "ppo_suite_settle_12m_noent_lowlr.yaml").model_dump())
    differing = {k for k in longer.keys() | slower.keys() if longer.get(k) != slower.get(k)}
    assert differing == {"ppo.learning_rate", "name"}
    assert slower["ppo.learning_rate"] < longer["ppo.learning_rate"]


def test_the_sac_pilots_differ_from_the_settle_sac_in_updates_per_env_step_alone():
    settle = _flat(load_train_config(CONFIGS / "sac_suite_settle.yaml").model_dump())
    for name, steps, total in (("sac_suite_settle_utd8", 8, 1_000_000), ("sac_suite_settle_utd4", 4, None)):
        pilot = _flat(load_train_config(CONFIGS / f"{name}.yaml").model_dump())
        differing = {k for k in settle.keys() | pilot.keys() if settle.get(k) != pilot.get(k)}
        assert differing == {"sac.gradient_steps", "name"} | ({"train.total_timesteps"} if total else set())
        assert pilot["sac.gradient_steps"] == steps and pilot["sac.train_freq"] == settle["sac.train_freq"]
        assert pilot["train.total_timesteps"] == (total or settle["train.total_timesteps"])


def test_the_sac_scale_pilots_differ_from_the_settle_sac_in_what_they_name():
    settle = _flat(load_train_config(CONFIGS / "sac_suite_settle.yaml").model_dump())
    for name, key, value in (("sac_suite_settle_raw", "sac.norm_reward", False),
                             ("sac_suite_settle_g98", "sac.gamma", 0.98)):
        pilot = _flat(load_train_config(CONFIGS / f"{name}.yaml").model_dump())
        differing = {k for k in settle.keys() | pilot.keys() if settle.get(k) != pilot.get(k)}
        assert differing == {key, "name"} and pilot[key] == value
    assert "sac.norm_reward" not in settle  # on, as every committed model's: recorded as before
    raw = _flat(load_train_config(CONFIGS / "sac_suite_settle_raw.yaml").model_dump())
    lr = _flat(load_train_config(CONFIGS / "sac_suite_settle_raw_lr.yaml").model_dump())
    assert {k for k in raw.keys() | lr.keys() if raw.get(k) != lr.get(k)} == {"sac.learning_rate", "name"}
    utd = _flat(load_train_config(CONFIGS / "sac_suite_settle_raw_lr_utd4.yaml").model_dump())
    assert {k for k in lr.keys() | utd.keys() if lr.get(k) != utd.get(k)} == {
        "sac.gradient_steps", "train.total_timesteps", "name"}
    assert lr["sac.learning_rate"] < raw["sac.learning_rate"] and utd["sac.gradient_steps"] == 4


def test_the_fixed_entropy_sac_pilot_differs_from_the_raw_sac_in_what_it_names():
    raw = _flat(load_train_config(CONFIGS / "sac_suite_settle_raw.yaml").model_dump())
    ent = _flat(load_train_config(CONFIGS / "sac_suite_settle_raw_ent.yaml").model_dump())
    differing = {k for k in raw.keys() | ent.keys() if raw.get(k) != ent.get(k)}
    assert differing == {"sac.ent_coef", "train.total_timesteps", "curve.keep", "name"}
    assert raw["sac.ent_coef"] == "auto" and ent["sac.ent_coef"] == 0.02 and ent["curve.keep"] == "best"


def test_the_settle_sac_is_the_fast_sac_with_ppo_settles_fine_error_potential():
    fast = _flat(load_train_config(CONFIGS / "sac_suite_fast.yaml").model_dump())
    settle_cfg = load_train_config(CONFIGS / "sac_suite_settle.yaml")
    settle = _flat(settle_cfg.model_dump())
    differing = {k for k in fast.keys() | settle.keys() if fast.get(k) != settle.get(k)}
    assert differing == {"env.reward.fine_weight", "env.reward.fine_mm", "name"}
    ppo = load_train_config(CONFIGS / "ppo_suite_settle.yaml").env.reward
    assert settle_cfg.env.reward == ppo and settle_cfg.sac.squashing == "tanh"
