# PPO baseline (stable-baselines3), one file per algorithm as rl-baselines3-zoo does.
# Train: pipealign train configs/ppo.yaml  (each seed into runs/train/ppo/seed<N>/)
# The shipped models are results/models/ppo/seed<N>/ (copied from such a run).
include: [parts/env_lunette.yaml]
env:
  sensing: fast          # training uses the projected ring; benchmarks evaluate on images
  horizon_steps: 300     # 6 s training episodes: more starts and disturbances per step
  reward: {error_scale_mm: 100.0, log_weight: 0.3, effort_weight: 0.01, bonus_band_mm: 0.25, bonus: 0.5}
randomisation:
  radius_mm: 350
  step_probability: 0.7
  ramp_probability: 0.15
  step_radius_mm: 250
  noise_scale: [0.5, 2.0]
  latency_probability: 0.3
  max_extra_latency_steps: 2
  calibration_probability: 0.0
split: {train_seed: 1, eval_seed: 2, eval_episodes: 8}
ppo:
  learning_rate: 1.0e-3
  lr_schedule: constant
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch: [64, 64]
  log_std_init: -1.0
train:
  total_timesteps: 800000
  n_envs: 4
  vec_env: dummy        # the env steps in ~0.1 ms: SubprocVecEnv's IPC would cost more (subproc: --set)
  eval_freq: 50000
  checkpoint_freq: 100000
  seeds: [0, 1, 2]
