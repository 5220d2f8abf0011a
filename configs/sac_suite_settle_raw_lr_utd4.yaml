# sac_suite_settle_raw_lr.yaml with four gradient steps per 64 env steps on 1M steps: the same
# rate with four times the updates per sample (about 62,000 updates, twice raw_lr's 31,000).
# Train: pipealign train configs/sac_suite_settle_raw_lr_utd4.yaml  ->  runs/train/sac_suite_settle_raw_lr_utd4/seed<N>/
include: [sac_suite_settle_raw_lr.yaml]
name: sac_suite_settle_raw_lr_utd4
sac: {gradient_steps: 4}
train: {total_timesteps: 1000000}
