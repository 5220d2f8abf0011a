# Tuning for the task suite: each classical controller tuned on the suite's tasks that fast
# sensing can run (the dynamics and sensing-fault tasks; the image-only tasks, the realistic
# world and the rotated rigs, are left out, as they are of PPO's training), on a tuning split
# of its own (master seed 1818: other base scenarios and, keyed by it, other condition draws
# from the same ranges). Budget: the env steps of 45 full trials (6 scenarios x 12 tasks, 1,822,500
# steps), the same for each controller, pruned trials counted at what they ran, in batches of
# 2 scenarios (the median pruner's steps).
#   pipealign tune configs/tune_suite.yaml --controller pid_pbvs  ->  configs/tuned/suite/pid_pbvs.yaml
include: [suite.yaml]
controllers:
  - {name: pid_pbvs}
  - {name: ibvs}
  - {name: mpc}
tuning:
  master_seed: 1818
  scenarios: 6
  batch: 2
  trials: 45
  budget: steps  # 45 full trials' env steps, pruned trials counted at what they ran
  sampler_seed: 0
  set: suite
  env: {sensing: fast}
  variants: [nominal, plant-mismatch, vibration, ramp, latency, actuator, sensing, large-offsets,
             heavy-pipe, low-rate, precision, hard-rig]
