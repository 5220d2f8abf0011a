# The classical controllers and the oracle, as every comparison config lists them.
controllers:
  - {name: pid_pbvs}
  - {name: ibvs, label: ibvs_analytic, config: {interaction: analytic}}
  - {name: ibvs, label: ibvs_numeric, config: {interaction: numeric}}
  - {name: ibvs, label: ibvs_broyden, config: {interaction: broyden}}
  - {name: mpc}
  - {name: time_optimal_oracle}
run:
  baseline: pid_pbvs
