# The ablation's "conditions" row (configs/ablation_learned.yaml): ppo_suite_settle.yaml (the
# settle reward with the fine-error potential, the fast learner, 80 gradient steps a rollout, 4M
# steps) trained on the old distribution instead of the suite's: ppo_suite.yaml's nine condition
# families on the nominal plant (the vibration's frequency uniform, the heavy pipe as a slow
# motor without its acceleration limit, no 80 ms camera, no 0.2 mm band). Against ppo.settle it
# isolates what training on the suite's conditions bought. The list is ppo_suite.yaml's, repeated
# because a list cannot be taken out of an include (tests/test_training_config.py checks that
# they are equal). Three seeds: an ablation row, not a suite entry.
# Train: pipealign train configs/ppo_suite_settle_old_conditions.yaml  ->  runs/train/ppo_suite_settle_old_conditions/seed<N>/
include: [ppo_suite_settle.yaml]
name: ppo_suite_settle_old_conditions
randomisation:
  families: []
  conditions:
    - {seed: 12, tau_scale: [0.5, 3.0], speed_limit_scale: [0.8, 1.2], motor_gain: [0.85, 1.15], command_delay_steps: [0, 2]}
    - {seed: 13, vibration_hz: [0.2, 4.0], vibration_mm: [0.5, 10.0], random_walk_mm_per_sqrt_s: [0.0, 2.0]}
    - {seed: 14, ramp_mm_s: [1.0, 20.0]}
    - {seed: 15, latency_steps: [0, 4]}
    - {seed: 16, backlash_mm: [0.5, 2.0], deadband_mm_s: [0.0, 2.0], stiction_mm_s: [0.0, 3.0], stall_probability: 0.5}
    - {seed: 17, dropped_bursts: [1, 3], occlusion_deg: [0.0, 180.0], laser_power: [0.3, 0.6]}
    - {seed: 19, offset_radius_mm: [380.0, 430.0]}
    - {seed: 20, tau_scale: [20.0, 60.0]}
    - {seed: 21, tau_scale: [1.0, 3.0], speed_limit_scale: [0.7, 1.0], motor_gain: [0.85, 1.15], latency_steps: [1, 3], backlash_mm: [0.5, 1.5], deadband_mm_s: [0.0, 1.0], dropped_bursts: [0, 2], occlusion_deg: [0.0, 120.0], noise_scale: [2.0, 4.0]}
train: {seeds: [0, 1, 2]}
