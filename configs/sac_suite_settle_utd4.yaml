# sac_suite_settle.yaml with four gradient steps per 64 env steps (one per 16) instead of one, on
# its 2M steps: the same 125,000 updates as sac_suite_settle_utd8.yaml on twice the env samples.
# A pilot beside it, chosen between on the tuning-split curves.
# Train: pipealign train configs/sac_suite_settle_utd4.yaml  ->  runs/train/sac_suite_settle_utd4/seed<N>/
include: [sac_suite_settle.yaml]
name: sac_suite_settle_utd4
sac: {gradient_steps: 4}
