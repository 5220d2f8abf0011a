"""Tuning and training: a controller's parameters tuned on a config's tuning split (Optuna),
and the learned baseline trained from a config (stable-baselines3)."""

from __future__ import annotations

import argparse

from pipealign.cli.arguments import Verb, config_arguments, job, run_arguments

GROUP = "tune and train"


def tune_arguments(p: argparse.ArgumentParser) -> None:
    config_arguments(p, "a YAML config with a tuning split, e.g. configs/tune.yaml")
    p.add_argument("--controller", required=True, help="the controller to tune: pid_pbvs, ibvs, mpc, "
                   "a learned one (ppo, sac, recurrent_ppo: with --recipe), or a plugin's "
                   "package.module:Class, path/to/file.py:Class or entry point")
    p.add_argument("--recipe", default=None, help="a learned controller's training config with a "
                   "tuning section, e.g. configs/ppo_suite_history.yaml: its hyperparameters are tuned")
    p.add_argument("--trials", type=int, default=None, help="trials (default: the config's tuning.trials)")
    p.add_argument("--out", default=None, help="output (default tuned/<controller>.yaml beside CONFIG)")
    run_arguments(p, "runs/tune", "studies (sqlite, by name)")


def train_arguments(p: argparse.ArgumentParser) -> None:
    config_arguments(p, "a training config, e.g. configs/ppo.yaml")
    p.add_argument("--out", default=None,
                   help="run folder (default runs/train/<config name>); each seed in seed<N>/")
    p.add_argument("--seed", type=int, action="append", default=None,
                   help="training seed (repeatable; default: the config's train.seeds)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel environments (default: the config's)")
    p.add_argument("--resume", default=None, metavar="CHECKPOINT",
                   help="continue from a checkpoint (checkpoints/<algorithm>_<N>_steps.zip), one seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


VERBS = (
    Verb('tune', "tune a controller's parameters on a config's tuning split (Optuna)",
         tune_arguments, job("jobs.learned_tuning", "tune_command")),
    Verb('train', "train a learned baseline (PPO, SAC, RecurrentPPO) from a config",
         train_arguments, job("jobs.training", "train_command")),
)
