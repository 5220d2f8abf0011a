# The controllers every comparison config lists: the classical ones, the shipped PPO policy
# (three training seeds, results/models/ppo/seed<N>/) and the time-optimal oracle.
controllers:
  - {name: pid_pbvs}
  - {name: ibvs}
  - {name: mpc}
  - {name: ppo, training_seeds: [0, 1, 2]}
  - {name: time_optimal_oracle}
run:
  baseline: pid_pbvs
