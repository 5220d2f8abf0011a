# pipealign tune's output for mpc: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: mpc
params:
  horizon: 26
  r: 0.0022725601605614876
  r_delta: 3.758174552424436e-05
  process_noise_disturbance_mm: 10.236827553850656
search:
  horizon: 26
  r: 0.0022725601605614876
  r_delta: 3.758174552424436e-05
  process_noise_disturbance_mm: 10.236827553850656
study:
  name: tune_suite-mpc-648025ccfb
  storage: runs/tune/tune_suite-mpc-648025ccfb.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 2 scenarios)
  objective: iqm of the normalized score (bound / settling time, 0 when censored or
    failed) over the tuning split's episodes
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
  trials_complete: 36
  trials_pruned: 24
  trials_failed: 0
  episode_budget: 2880
  episode_budget_note: 60 trials x 6 scenarios x 8 variant(s); pruned trials stop
    early
  episodes_run: 2128
  episodes_run_this_session: 0
  best_trial: 38
  best_value: 0.9361306090107381
  best_settled_share: 0.7708333333333334
  designed_value: 0.8669357834600447
  designed_settled_share: 0.7708333333333334
  trials_time_s: 478.0
  wall_time_this_session_s: 11.3
  git_commit: 0271d27fd27d5ac350cdb8f4ddea3937117d501e
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - mpc
  - --workers
  - '2'
  - --no-progress
  - --out
  - /tmp/tuned_mpc.yaml
  cpus: 2
