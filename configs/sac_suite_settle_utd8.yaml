# sac_suite_settle.yaml with eight gradient steps per 64 env steps (one per 8) instead of one: the
# two pilot seeds of sac_suite_settle got about 31,000 updates in 2M steps and did not learn. 1M
# steps, about 125,000 updates (13 ms each here: about 30 minutes a seed). A pilot, chosen between
# on its tuning-split curve with sac_suite_settle_utd4.yaml.
# Train: pipealign train configs/sac_suite_settle_utd8.yaml  ->  runs/train/sac_suite_settle_utd8/seed<N>/
include: [sac_suite_settle.yaml]
name: sac_suite_settle_utd8
sac: {gradient_steps: 8}
train: {total_timesteps: 1000000}
