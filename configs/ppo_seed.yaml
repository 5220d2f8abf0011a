# PPO for the seed's own rig (preset: seed; configs/seed_fig7.yaml): ppo_fast.yaml's recipe
# on the batched env, with the seed rig's 1 s, 100-step episodes (its 0.01 s loop), no extra
# latency or ramps (the seed's loop has none), and, since the rig has no speed limit (the
# policy's action scale is RigModel.speed_limit, 10 m/s there), a narrower start of the
# policy's exploration (log_std_init -3: a standard deviation of 5 % of the action, ~25 mm/s
# through the signed square near zero) and a shorter horizon of return (gamma 0.9: the seed's
# segments are 50 steps). Without these, 800k steps settled nothing (one try at the last stop).
# Train: pipealign train configs/ppo_seed.yaml  ->  runs/train/ppo_seed/seed<N>/
# The seed rig's models are results/models/ppo_seed/seed<N>/ (copied from such a run).
include: [ppo_fast.yaml]
env:
  preset: seed
  horizon_steps: 100
  reward: {error_scale_mm: 100.0, log_weight: 0.3, effort_weight: 0.0, bonus_band_mm: 0.25, bonus: 0.5}
randomisation: {latency_probability: 0.0, step_probability: 0.9, ramp_probability: 0.0}
ppo: {log_std_init: -3.0, gamma: 0.9}
