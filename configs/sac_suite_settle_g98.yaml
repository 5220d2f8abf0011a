# sac_suite_settle.yaml with the tuned SAC's shorter horizon: gamma 0.98 (50 steps, 1 s) instead of
# 0.995 (4 s). Shorter than the suite's bound plus dwell (about 3 s), so the return sees less of
# the settling; a pilot of whether the long discount is what keeps SAC from learning on this
# reward (the tuned SAC that learned had 0.95 and the old reward). Beside sac_suite_settle_raw.yaml.
# Train: pipealign train configs/sac_suite_settle_g98.yaml  ->  runs/train/sac_suite_settle_g98/seed<N>/
include: [sac_suite_settle.yaml]
name: sac_suite_settle_g98
sac: {gamma: 0.98}
