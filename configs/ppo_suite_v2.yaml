# PPO for the task suite with the reward that pays for what the suite scores (issue 40):
# ppo_suite.yaml's world, conditions, features, network and split, with the `settle` reward
# (envs/config.py: on the simulator's true error, -1 a step until settled in the suite's 1 mm
# band for its 1 s dwell, shaping toward the band at the speed limit, a failure costing the
# episode's 300 steps; the policy still sees only the measurement) and a discount of 0.995: a
# 200-step (4 s) horizon, the suite's median bound (2.1 s) plus the dwell, below the failure's
# cost. Measured on the tuning split (docs/training.md): the discounted return of
# scripted laws ranks them as their scores do with Spearman 0.90 at 0.98, 0.95 at 0.99, 0.98 at
# 0.995. The ablation's "reward" row against ppo_suite.yaml.
# Train: pipealign train configs/ppo_suite_v2.yaml  ->  runs/train/ppo_suite_v2/seed<N>/
include: [ppo_suite.yaml]
name: ppo_suite_v2
env:
  reward: {kind: settle, band_mm: 1.0, dwell_s: 1.0}
ppo: {gamma: 0.995}
