# IBVS with the three interaction-matrix estimates (analytic, numeric at the goal, Broyden
# updates) on the paper's experiment, PID-PBVS as the baseline.
include: [paper.yaml]
controllers:
  - {name: pid_pbvs}
  - {name: ibvs, label: ibvs_analytic, config: {interaction: analytic}}
  - {name: ibvs, label: ibvs_numeric, config: {interaction: numeric}}
  - {name: ibvs, label: ibvs_broyden, config: {interaction: broyden}}
