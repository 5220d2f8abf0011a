# SAC on ppo.settle's reward (issue 40): sac_suite_fast.yaml's recipe (the settle reward, plain
# tanh squashing, every scored task's family with the control period an input, the tuned SAC's
# history and hyperparameters, 64 envs and one gradient step per 64 env steps) plus the
# fine-error potential of ppo_suite_settle.yaml (-2 log(1 + |e| / 0.2 mm): it goes on pulling
# inside the 1 mm band, where the settle reward is flat; the PPO ablation's row without it
# learned on one seed of three). No classical law or teacher inside: a pure entry. SAC keeps
# its automatic entropy coefficient. 2M steps a seed; pilot seeds first, chosen on their
# tuning-split curves.
# Train: pipealign train configs/sac_suite_settle.yaml  ->  runs/train/sac_suite_settle/seed<N>/
include: [sac_suite_fast.yaml]
name: sac_suite_settle
env:
  reward: {kind: settle, band_mm: 1.0, dwell_s: 1.0, fine_weight: 2.0, fine_mm: 0.2}
