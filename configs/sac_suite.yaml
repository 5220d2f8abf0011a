# SAC (stable-baselines3) for the task suite: ppo_suite.yaml's world, reward, conditions, split
# and features with ppo_suite_history.yaml's history of 8 frames; SB3's SAC defaults (learned
# entropy coefficient, one gradient step per step of each env) with the symmetric actor
# (controllers/sac_policy.py) and 150k steps (about 5 minutes a seed on one core: SAC's gradient
# steps, not the env, cost the time). Its tuning section is the SAC study's:
#   pipealign tune configs/tune_suite.yaml --controller sac --recipe configs/sac_suite.yaml
#   -> configs/tuned/suite/sac.yaml
# Train: pipealign train configs/sac_suite.yaml  ->  runs/train/sac_suite/seed<N>/
include: [ppo_suite.yaml]
name: sac_suite
algorithm: sac
ppo: null   # ppo_suite.yaml's PPO section: SAC's is below
history: 8
sac: {learning_rate: 3.0e-4, buffer_size: 300000, learning_starts: 5000, batch_size: 256, tau: 0.005,
      gamma: 0.98, train_freq: 1, gradient_steps: 1, net_arch: [64, 64], log_std_init: -3.0}
train: {total_timesteps: 150000}
tuning: {budget_steps: 1200000, trial_steps: 150000, report_every: 50000, report_scenarios: 2}
