# pipealign tune's output for mpc: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: mpc
params:
  horizon: 23
  r: 0.0023010524295553263
  r_delta: 7.017510553224558e-06
  process_noise_disturbance_mm: 18.996779289231725
search:
  horizon: 23
  r: 0.0023010524295553263
  r_delta: 7.017510553224558e-06
  process_noise_disturbance_mm: 18.996779289231725
study:
  name: tune_suite-mpc-07523c5f1d
  storage: runs/tune/tune_suite-mpc-07523c5f1d.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 2 scenarios)
  objective: iqm of the normalized score (bound / settling time, or a tracking task's
    share of the disturbance rejected; 0 when censored or failed) over the tuning
    split's episodes
  tuning_split:
    master_seed: 1818
    scenarios: 6
    radius_mm: 300.0
    step_radius_mm: 200.0
    variants: 8
    evaluation_master_seed: 2040
  config: tune_suite
  split_config_hash: 81e30ae4161cf665
  trials: 60
  trials_complete: 45
  trials_pruned: 42
  trials_failed: 0
  episode_budget: 2880
  episode_budget_note: 60 trials x 6 scenarios x 8 variant(s); pruned trials stop
    early
  episodes_run: 2880
  budget: steps
  steps_budget: 1728000
  steps_run: 1728000
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 0
  best_trial: 72
  best_value: 0.9361190963440236
  best_settled_share: 0.7708333333333334
  designed_value: 0.8667660965930679
  designed_settled_share: 0.7708333333333334
  trials_time_s: 951.7
  wall_time_this_session_s: 62.9
  git_commit: a9eddf8a4a20f260b60a1cb6131dbd487d8032a7
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - mpc
  - --workers
  - '1'
  - --no-progress
  - --out
  - /tmp/tuned_mpc.yaml
  cpus: 2
