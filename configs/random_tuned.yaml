# Do the tuned parameters generalise? random.yaml's evaluation split (master seed 2027, never
# seen by the tuning split's 1717), the classical controllers designed and tuned, at 640 px.
include: [parts/env_lunette.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 100, master_seed: 2027}
controllers:
  - {name: pid_pbvs}
  - {name: pid_pbvs, params: tuned}
  - {name: ibvs}
  - {name: ibvs, params: tuned}
  - {name: mpc}
  - {name: mpc, params: tuned}
run: {workers: 2, baseline: pid_pbvs, trajectories: first}
