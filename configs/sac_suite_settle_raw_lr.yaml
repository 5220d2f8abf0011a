# sac_suite_settle_raw.yaml at a learning rate of 3e-4 (SB3's default) instead of the tuned 2e-3:
# with the reward unnormalised the raw pilot's curve rose to 0.35 at 500k steps, a third of its
# episodes settled, then fell back to 0.10, the instability a smaller step damps. A pilot beside
# sac_suite_settle_raw_lr_utd4.yaml.
# Train: pipealign train configs/sac_suite_settle_raw_lr.yaml  ->  runs/train/sac_suite_settle_raw_lr/seed<N>/
include: [sac_suite_settle_raw.yaml]
name: sac_suite_settle_raw_lr
sac: {learning_rate: 3.0e-4}
