# pipealign tune's split (benchmarks/jobs/tune.py): each classical controller is tuned on the same
# budget, the env steps of 60 full trials x 30 random scenarios (1,080,000 steps; pruned trials
# counted at what they ran; offsets within 300 mm, steps within 200 mm) drawn from master seed
# 1717, fast sensing at 640 px; the evaluation split below is random.yaml's (master seed 2027),
# which the tuning split must not share.
#   pipealign tune configs/tune.yaml --controller pid_pbvs   ->  configs/tuned/pid_pbvs.yaml
include: [parts/env_lunette.yaml]
env: {resolution: 640, sensing: fast}
scenarios: {kind: random, n: 100, master_seed: 2027}
controllers:
  - {name: pid_pbvs}
  - {name: ibvs}
  - {name: mpc}
tuning: {master_seed: 1717, scenarios: 30, batch: 6, trials: 60, budget: steps, sampler_seed: 0}
run: {workers: 2, baseline: pid_pbvs}
