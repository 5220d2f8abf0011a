# PPO retrained for the task suite (configs/suite.yaml): ppo.yaml's recipe and randomisation,
# each training scenario also taking one of the suite's condition families (or none, equal
# chances; envs/world/conditions.py): plant mismatch, vibration, ramps, latency, actuator and
# sensing faults, large offsets. Same ranges as the suite's tasks (the vibration's frequency
# drawn uniformly here, log-uniformly in the suite), other streams (the training master seed),
# so no suite scenario is trained on. The image-only tasks (the realistic world,
# rotated rigs) have no counterpart in fast sensing and are left out of training.
# Train: pipealign train configs/ppo_suite.yaml   ->  runs/train/ppo_suite/seed<N>/
# The suite's models are results/models/ppo_suite/seed<N>/ (copied from such a run).
include: [ppo.yaml]
randomisation:
  conditions:
    - {seed: 12, tau_scale: [0.5, 3.0], speed_limit_scale: [0.8, 1.2], motor_gain: [0.85, 1.15], command_delay_steps: [0, 2]}
    - {seed: 13, vibration_hz: [0.2, 4.0], vibration_mm: [0.5, 10.0], random_walk_mm_per_sqrt_s: [0.0, 2.0]}
    - {seed: 14, ramp_mm_s: [1.0, 20.0]}
    - {seed: 15, latency_steps: [0, 4]}
    - {seed: 16, backlash_mm: [0.5, 2.0], deadband_mm_s: [0.0, 2.0], stiction_mm_s: [0.0, 3.0], stall_probability: 0.5}
    - {seed: 17, dropped_bursts: [1, 3], occlusion_deg: [0.0, 180.0], laser_power: [0.3, 0.6]}
    - {seed: 19, offset_radius_mm: [380.0, 430.0]}
