# The paper's experiment (paper.yaml's scenario and seeds) with each classical controller twice:
# as designed from the rig's model and as tuned by pipealign tune on its own split
# (configs/tune.yaml, master seed 1717; configs/tuned/<name>.yaml), rows <name> and <name>.tuned.
include: [parts/env_lunette.yaml]
scenarios: {kind: paper, noisy_runs: 20, master_seed: 2026}
controllers:
  - {name: pid_pbvs}
  - {name: pid_pbvs, params: tuned}
  - {name: ibvs}
  - {name: ibvs, params: tuned}
  - {name: mpc}
  - {name: mpc, params: tuned}
  - {name: time_optimal_oracle}
run: {workers: 2, baseline: pid_pbvs}
