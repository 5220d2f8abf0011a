# ppo_residual_settle.yaml with a wider start of exploration: std 0.3 of the correction's bound
# (log_std_init -1.2) against 0.1, so the first rollouts try corrections large enough to change
# a settling time. A pilot beside it, chosen between on the tuning-split curve.
# Train: pipealign train configs/ppo_residual_settle_wide.yaml  ->  runs/train/ppo_residual_settle_wide/seed<N>/
include: [ppo_residual_settle.yaml]
name: ppo_residual_settle_wide
ppo: {log_std_init: -1.2}
