# RL training on the suite's conditions: one family per scored task of configs/tune_suite.yaml's
# tuning split, each as that split draws it (env overrides, conditions, band), equal chances,
# none left out (envs/world/conditions.py TrainingFamily; benchmarks/jobs/family_envs.py): the
# heavy pipe with its acceleration limit, vibration log-uniform, the 80 ms camera period, the
# precision band, the hard rig. Same ranges as the tasks (tests/test_training_conditions.py
# fails if one drifts), other condition seeds and the training split's master seed, so no suite
# or tuning scenario is trained on. Episodes keep the recipe's length in seconds (the 80 ms
# family's horizon in steps follows). Needs train.vec_env: batched; a recipe for several camera
# rates sets period_feature: true (the policy is told the control period).
randomisation:
  conditions: []
  families:
    - {label: nominal}
    - {label: plant-mismatch, conditions: {seed: 12, tau_scale: [0.5, 3.0], speed_limit_scale: [0.8, 1.2], motor_gain: [0.85, 1.15], command_delay_steps: [0, 2]}}
    - {label: vibration, conditions: {seed: 13, vibration_hz: [0.2, 4.0], vibration_mm: [0.5, 10.0], vibration_spacing: log, random_walk_mm_per_sqrt_s: [0.0, 2.0]}}
    - {label: ramp, conditions: {seed: 14, ramp_mm_s: [1.0, 20.0]}}
    - {label: latency, conditions: {seed: 15, latency_steps: [0, 4]}}
    - {label: actuator, conditions: {seed: 16, backlash_mm: [0.5, 2.0], deadband_mm_s: [0.0, 2.0], stiction_mm_s: [0.0, 3.0], stall_probability: 0.5}}
    - {label: sensing, conditions: {seed: 17, dropped_bursts: [1, 3], occlusion_deg: [0.0, 180.0], laser_power: [0.3, 0.6]}}
    - {label: large-offsets, conditions: {seed: 19, offset_radius_mm: [380.0, 430.0]}}
    - {label: heavy-pipe, env: {lunette: {tau_s: 1.5, accel_limit_mm_s2: 150.0}}, conditions: {seed: 20, tau_scale: [0.667, 2.0]}}
    - {label: low-rate, env: {dt_s: 0.08}}
    - {label: precision, band_mm: 0.2}
    - {label: hard-rig, conditions: {seed: 21, tau_scale: [1.0, 3.0], speed_limit_scale: [0.7, 1.0], motor_gain: [0.85, 1.15], latency_steps: [1, 3], backlash_mm: [0.5, 1.5], deadband_mm_s: [0.0, 1.0], dropped_bursts: [0, 2], occlusion_deg: [0.0, 120.0], noise_scale: [2.0, 4.0]}}
train: {vec_env: batched}
