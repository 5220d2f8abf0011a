# The suite's tuned SAC: sac_suite.yaml's recipe with the hyperparameters of the SAC study
# (configs/tuned/suite/sac.yaml:
#   pipealign tune configs/tune_suite.yaml --controller sac --recipe configs/sac_suite.yaml)
# at the study's trial length, 150k steps (its curves flatten from about 100k), five seeds, each
# with its learning curve on the first 2 scenarios of the suite's tuning split, keeping its best
# point as the tuned PPO does (`keep: best`: chosen on the tuning split only; the last policy is
# model_last.zip).
# Train: pipealign train configs/sac_suite_tuned.yaml  ->  runs/train/sac_suite_tuned/seed<N>/
# The suite's models are results/models/sac_suite_tuned/seed<N>/ (copied from such a run).
include: [sac_suite.yaml]
name: sac_suite_tuned
tuned: configs/tuned/suite/sac.yaml
train: {total_timesteps: 150000, seeds: [0, 1, 2, 3, 4]}
curve: {config: configs/tune_suite.yaml, every: 25000, scenarios: 2, keep: best}
