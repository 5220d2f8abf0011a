# The residual on ppo.settle's learner: configs/ppo_residual.yaml (PPO's bounded correction on the
# tuned PID-PBVS) with the suite's pure PPO's reward and gradient steps (ppo_suite_settle.yaml):
# the fine-error potential -2 log(1 + |e| / 0.2 mm), which goes on pulling inside the 1 mm band
# where the law's remaining error is, and ten epochs of minibatches of 2,048 a rollout. The
# residual of ppo_residual.yaml, on ppo_suite_fast's reward and four epochs, stayed at the law's
# own tuning-split score for 3M steps. Not a pure learned entry: the law runs inside it.
# Train: pipealign train configs/ppo_residual_settle.yaml  ->  runs/train/ppo_residual_settle/seed<N>/
include: [ppo_residual.yaml]
name: ppo_residual_settle
env:
  reward: {kind: settle, band_mm: 1.0, dwell_s: 1.0, fine_weight: 2.0, fine_mm: 0.2}
ppo: {batch_size: 2048, n_epochs: 10}
train: {total_timesteps: 4000000}
