# pipealign tune's output for mpc: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: mpc
params:
  horizon: 34
  r: 0.004367661338945066
  r_delta: 4.796032407944007e-07
  process_noise_disturbance_mm: 13.87563526165285
search:
  horizon: 34
  r: 0.004367661338945066
  r_delta: 4.796032407944007e-07
  process_noise_disturbance_mm: 13.87563526165285
study:
  name: tune_suite-mpc-1537b1ee59
  storage: /tmp/tunestoreA/tune_suite-mpc-1537b1ee59.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 2 scenarios)
  objective: the mean over the tasks of each task's iqm of the normalized score (bound
    / settling time, or a tracking task's share of the disturbance rejected; 0 when
    censored or failed) over its episodes of the tuning split
  tuning_split:
    master_seed: 1818
    scenarios: 6
    radius_mm: 300.0
    step_radius_mm: 200.0
    variants: 12
    evaluation_master_seed: 2040
  config: tune_suite
  split_config_hash: 4b5a72d033cd5281
  trials: 45
  trials_complete: 34
  trials_pruned: 30
  trials_failed: 0
  episode_budget: 3240
  episode_budget_note: 45 trials x 6 scenarios x 12 variant(s); pruned trials stop
    early
  episodes_run: 3264
  budget: steps
  steps_budget: 1822500
  steps_run: 1836000
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 3336
  best_trial: 45
  best_value: 0.76240723563637
  best_settled_share: 0.75
  designed_value: 0.6846470520598483
  designed_settled_share: 0.75
  trials_time_s: 1431.4
  wall_time_this_session_s: 1497.3
  git_commit: 67cdbc6f954b4761a6ecef62c2e2377a797d6878
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - mpc
  - --out
  - /tmp/tunedA/suite_mpc.yaml
  - --store
  - /tmp/tunestoreA
  - --no-progress
  cpus: 2
