# ppo_suite_settle_8m.yaml (the suite's ppo.settle with 8M steps) with the learning rate taken
# linearly to 0 over the run, as rl-baselines3-zoo's PPO recipes for long budgets do. At a
# constant rate the 8M seeds' tuning-split curves peak near 3.5-4.5M and fall back (seed 0 from
# 0.60 at 3M to 0.14 at 8M); a rate that shrinks is the standard remedy for that late instability.
# Chosen on those curves, the tuning split only.
# Train: pipealign train configs/ppo_suite_settle_8m_linear.yaml  ->  runs/train/ppo_suite_settle_8m_linear/seed<N>/
include: [ppo_suite_settle_8m.yaml]
name: ppo_suite_settle_8m_linear
ppo: {lr_schedule: linear}
