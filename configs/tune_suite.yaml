# Tuning for the task suite: each classical controller tuned on the suite's tasks that fast
# sensing can run (the dynamics and sensing-fault tasks; the image-only tasks, the realistic
# world and the rotated rigs, are left out, as they are of PPO's training), on a tuning split
# of its own (master seed 1818: other base scenarios and, keyed by it, other condition draws
# from the same ranges). Budget: 60 trials x 6 scenarios x 8 tasks = 2,880 episodes per
# controller, the same for each, in batches of 2 scenarios (the median pruner's steps).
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
  trials: 60
  budget: steps  # 60 full trials' env steps, pruned trials counted at what they ran
  sampler_seed: 0
  set: suite
  env: {sensing: fast}
  variants: [nominal, plant-mismatch, vibration, ramp, latency, actuator, sensing, large-offsets]
