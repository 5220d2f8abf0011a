"""Ablation recipes that repeat another's keys (an include cannot take a reward out) stay that
recipe but for what they ablate."""

from pathlib import Path

from pipealign.benchmarks.spec.train_config import load_train_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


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
