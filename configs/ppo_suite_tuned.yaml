# The suite's tuned PPO: ppo_suite_history.yaml's recipe (8 frames of history, the suite's
# conditions) with the hyperparameters of the PPO study (configs/tuned/suite/ppo.yaml:
#   pipealign tune configs/tune_suite.yaml --controller ppo --recipe configs/ppo_suite_history.yaml)
# trained for 800k steps, the memoryless recipe's budget (the study's trials ran 400k, and the
# curves of seeds trained that long still rose at the end), five seeds, each with its learning
# curve on the first 2 scenarios of the suite's tuning split; each seed keeps its curve's best
# point (`keep: best`, a choice made on the tuning split only; the last policy is model_last.zip).
# Train: pipealign train configs/ppo_suite_tuned.yaml  ->  runs/train/ppo_suite_tuned/seed<N>/
# The suite's models are results/models/ppo_suite_tuned/seed<N>/ (copied from such a run).
include: [ppo_suite_history.yaml]
name: ppo_suite_tuned
tuned: configs/tuned/suite/ppo.yaml
train: {total_timesteps: 800000, seeds: [0, 1, 2, 3, 4]}
curve: {config: configs/tune_suite.yaml, every: 50000, scenarios: 2, keep: best}
