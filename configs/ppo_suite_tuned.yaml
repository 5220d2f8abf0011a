# The suite's tuned PPO: ppo_suite_history.yaml's recipe (8 frames of history, the suite's
# conditions) with the hyperparameters of the PPO study (configs/tuned/suite/ppo.yaml:
#   pipealign tune configs/tune_suite.yaml --controller ppo --recipe configs/ppo_suite_history.yaml)
# at the study's trial length, 400k steps (a seed in under 5 minutes on one core), five seeds,
# each with its learning curve on the first 2 scenarios of the suite's tuning split; each seed's
# last policy. 800k steps keeping each curve's best point did no better on the whole tuning split
# (a mean of 0.335 over five seeds against 0.365: docs/training.md), so the cheaper stays.
# Train: pipealign train configs/ppo_suite_tuned.yaml  ->  runs/train/ppo_suite_tuned/seed<N>/
# The suite's models are results/models/ppo_suite_tuned/seed<N>/ (copied from such a run).
include: [ppo_suite_history.yaml]
name: ppo_suite_tuned
tuned: configs/tuned/suite/ppo.yaml
train: {total_timesteps: 400000, seeds: [0, 1, 2, 3, 4]}
curve: {config: configs/tune_suite.yaml, every: 50000, scenarios: 2}
