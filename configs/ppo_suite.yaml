# PPO retrained for the task suite (configs/suite.yaml): ppo.yaml's recipe and randomisation,
# each training scenario also taking one of the suite's condition families (or none, equal
# chances; envs/world/conditions.py): plant mismatch, vibration, ramps, latency, actuator and
# sensing faults, large offsets, a heavy pipe, the hard rig's conditions at once. Same ranges as
# the suite's tasks (the vibration's frequency drawn uniformly here, log-uniformly in the suite;
# the heavy pipe as a 1-3 s time constant, 20-60 times the nominal 50 ms, its acceleration limit
# the nominal one: a condition scales the true plant, it cannot change the nominal one), other
# streams (the training master seed), so no suite scenario is trained on. The image-only tasks
# (the realistic world, rotated rigs) have no counterpart in fast sensing, and a policy acts at
# one control period (low-rate's 80 ms is not its 20 ms): those are left out of training; the
# precision task is the nominal one with a tighter band.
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
    - {seed: 20, tau_scale: [20.0, 60.0]}
    - {seed: 21, tau_scale: [1.0, 3.0], speed_limit_scale: [0.7, 1.0], motor_gain: [0.85, 1.15], latency_steps: [1, 3], backlash_mm: [0.5, 1.5], deadband_mm_s: [0.0, 1.0], dropped_bursts: [0, 2], occlusion_deg: [0.0, 120.0], noise_scale: [2.0, 4.0]}
