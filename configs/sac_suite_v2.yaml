# SAC for the task suite with the reward that pays for what the suite scores and a squashing
# that reaches the speed limit (issue 40): sac_suite.yaml's recipe (8 frames of history, the
# symmetric actor) with ppo_suite_v2.yaml's `settle` reward and discount (0.995: why there) and
# the `tanh` squashing (controllers/sac_policy.py: plain tanh scaled to a box a ninth wider than
# the limit, so the limit is commanded from tanh(m) = 0.9 on; recorded in the model). The
# ablation's "reward" and "squashing" rows against sac_suite.yaml (one of them alone:
# --set sac.squashing=signed-square).
# Train: pipealign train configs/sac_suite_v2.yaml  ->  runs/train/sac_suite_v2/seed<N>/
include: [sac_suite.yaml]
name: sac_suite_v2
env:
  reward: {kind: settle, band_mm: 1.0, dwell_s: 1.0}
sac: {gamma: 0.995, squashing: tanh}
