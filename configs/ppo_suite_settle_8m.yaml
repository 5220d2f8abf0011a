# The budget remedy of issue 40, alone: ppo_suite_settle.yaml (the suite's ppo.settle) with twice
# its steps, 8M a seed, and nothing else changed (constant learning rate, the last policy kept).
# With a constant rate the first 4M steps are ppo.settle's own, so its learning curve extends
# ppo.settle's and the ablation's ppo.settle-8M row is what the second 4M steps bought.
# Train: pipealign train configs/ppo_suite_settle_8m.yaml  ->  runs/train/ppo_suite_settle_8m/seed<N>/
include: [ppo_suite_settle.yaml]
name: ppo_suite_settle_8m
train: {total_timesteps: 8000000}
