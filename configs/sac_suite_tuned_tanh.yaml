# The ablation's "squashing" row (configs/ablation_learned.yaml): the suite's tuned SAC
# (sac_suite_tuned.yaml: its study's hyperparameters, 150k steps, the best curve point kept)
# with plain tanh scaled to the speed limit in place of the committed models' signed square,
# whose command only approaches the limit (controllers/sac_policy.py). Against sac.history-tuned
# it isolates what the squashing bought. Three seeds: an ablation row, not a suite entry.
# Train: pipealign train configs/sac_suite_tuned_tanh.yaml  ->  runs/train/sac_suite_tuned_tanh/seed<N>/
include: [sac_suite_tuned.yaml]
name: sac_suite_tuned_tanh
sac: {squashing: tanh}
train: {seeds: [0, 1, 2]}
