"""Training configs of the RL baseline (``pipealign train``): one pydantic schema, read like
the benchmark configs (``config.py``: includes, ``--set`` overrides, errors naming the field)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from pipealign.benchmarks.spec.config import load_validated
from pipealign.envs.config import EnvConfig
from pipealign.envs.world.conditions import TrainingRandomisation


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PPOHyperparameters(_Strict):
    """stable-baselines3 PPO's arguments (``n_steps`` per environment)."""

    learning_rate: float = Field(3e-4, gt=0)
    lr_schedule: Literal["constant", "linear"] = "constant"  # linear: down to 0 at the end
    n_steps: int = Field(1024, ge=8)
    batch_size: int = Field(256, ge=8)
    n_epochs: int = Field(10, ge=1)
    gamma: float = Field(0.98, gt=0, le=1)
    gae_lambda: float = Field(0.95, gt=0, le=1)
    clip_range: float = Field(0.2, gt=0)
    ent_coef: float = Field(0.0, ge=0)
    vf_coef: float = Field(0.5, gt=0)
    max_grad_norm: float = Field(0.5, gt=0)
    net_arch: list[int] = [64, 64]
    log_std_init: float = -1.0


class SplitSpec(_Strict):
    """Training and held-out evaluation scenarios come from different master seeds, so no
    evaluation scenario can appear in training."""

    train_seed: int = Field(1, ge=0)
    eval_seed: int = Field(2, ge=0)
    eval_episodes: int = Field(8, ge=1)

    @model_validator(mode="after")
    def _disjoint(self):
        if self.train_seed == self.eval_seed:
            raise ValueError(f"split.eval_seed: must differ from split.train_seed ({self.train_seed})")
        return self


class TrainRunSpec(_Strict):
    total_timesteps: int = Field(300_000, ge=1)
    n_envs: int = Field(4, ge=1, le=64)
    vec_env: Literal["subproc", "dummy", "batched"] = Field(
        "subproc", description="subproc or dummy: SB3's vec envs of single envs (the shipped "
        "models'); batched: the native batched env (envs/vector_env.py), fast sensing only")
    eval_freq: int = Field(25_000, ge=1, description="environment steps between evaluations")
    checkpoint_freq: int = Field(50_000, ge=1, description="environment steps between checkpoints")
    seeds: list[int] = [0, 1, 2]


class TrainConfig(_Strict):
    """A training run of the RL baseline (``pipealign train``)."""

    name: str
    algorithm: Literal["ppo"] = "ppo"
    env: EnvConfig = EnvConfig(sensing="fast")
    randomisation: TrainingRandomisation = TrainingRandomisation()
    split: SplitSpec = SplitSpec()
    ppo: PPOHyperparameters = PPOHyperparameters()
    train: TrainRunSpec = TrainRunSpec()


def load_train_config(path: str | Path, overrides: list[str] = ()) -> TrainConfig:
    """Read, compose, override and validate a training config (ValueError naming the field)."""
    return load_validated(TrainConfig, path, overrides)
