# A small config for smoke tests and CI: 640 px, two random scenarios, three controllers.
include: [parts/env_lunette.yaml]
env: {resolution: 640, horizon_steps: 300}
scenarios: {kind: random, n: 2, master_seed: 7, radius_mm: 150, step_radius_mm: 80}
controllers:
  - {name: pid_pbvs}
  - {name: ibvs}
  - {name: mpc}
run: {workers: 2, baseline: pid_pbvs, bootstrap_samples: 500}
