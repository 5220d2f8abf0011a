# The paper's Fig. 7 on the seed's own rig (docs/seed.md): the seed preset (an ideal integrator;
# a command moves the rig for the Unity server's 1/60 s frame while the loop's clock advances
# 0.01 s; 100 iterations; the step after iteration 50), the full image pipeline at the seed's
# 1920 px; one noiseless and 5 noisy runs. The seed's PID as its MATLAB loop computes it is
# compared with the digitized figure; every other controller is designed for this rig from its
# model, PPO trained on it (configs/ppo_seed.yaml, results/models/ppo_seed/). Metric windows:
# the seed rig's (benchmarks/spec/config.py RIG_METRICS: 0.1 s dwell and steady-state window on its
# 0.5 s segments).
env:
  preset: seed
  resolution: 1920
  sensing: image
scenarios: {kind: paper, noisy_runs: 5, master_seed: 2026}
controllers:
  - {name: pid_pbvs, label: pid_seed, config: {gains: seed, seed_loop: true}}
  - {name: pid_pbvs, label: pid_pbvs, config: {gains: design}}
  - {name: ibvs, config: {gain: design}}
  - {name: mpc}
  - {name: ppo, label: ppo.seed, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_seed}}
  - {name: time_optimal_oracle}
run: {workers: 2, baseline: pid_seed}
fig7: {controller: pid_seed}
