# pipealign tune's output for mpc: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: mpc
params:
  horizon: 31
  r: 0.0017514298946002484
  r_delta: 1.4139005547986862e-05
  process_noise_disturbance_mm: 2.068956187913428
search:
  horizon: 31
  r: 0.0017514298946002484
  r_delta: 1.4139005547986862e-05
  process_noise_disturbance_mm: 2.068956187913428
study:
  name: tune-mpc-c6fdce0b62
  storage: /tmp/tunestoreA/tune-mpc-c6fdce0b62.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 6 scenarios)
  objective: the mean over the tasks of each task's iqm of the normalized score (bound
    / settling time, or a tracking task's share of the disturbance rejected; 0 when
    censored or failed) over its episodes of the tuning split
  tuning_split:
    master_seed: 1717
    scenarios: 30
    radius_mm: 300.0
    step_radius_mm: 200.0
    variants: 1
    evaluation_master_seed: 2027
  config: tune
  split_config_hash: f8a285b4100d1e15
  trials: 60
  trials_complete: 53
  trials_pruned: 36
  trials_failed: 0
  episode_budget: 1800
  episode_budget_note: 60 trials x 30 scenarios x 1 variant(s); pruned trials stop
    early
  episodes_run: 1806
  budget: steps
  steps_budget: 1080000
  steps_run: 1083600
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 1836
  best_trial: 56
  best_value: 0.9596632660415882
  best_settled_share: 1.0
  designed_value: 0.8770569927860477
  designed_settled_share: 1.0
  trials_time_s: 670.8
  wall_time_this_session_s: 699.9
  git_commit: 67cdbc6f954b4761a6ecef62c2e2377a797d6878
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune.yaml
  - --controller
  - mpc
  - --out
  - /tmp/tunedA/mpc.yaml
  - --store
  - /tmp/tunestoreA
  - --no-progress
  cpus: 2
