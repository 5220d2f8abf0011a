# sac_suite_settle.yaml with the reward as it is, not divided by its return's running spread: the
# settle SAC pilots' logs showed a critic fitting a nearly flat value, a step's normalised reward
# being a few hundredths at gamma 0.995. A pilot, chosen between on its tuning-split curve with
# sac_suite_settle_g98.yaml.
# Train: pipealign train configs/sac_suite_settle_raw.yaml  ->  runs/train/sac_suite_settle_raw/seed<N>/
include: [sac_suite_settle.yaml]
name: sac_suite_settle_raw
sac: {norm_reward: false}
