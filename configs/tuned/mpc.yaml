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
  name: tune-mpc-cb6dc6d98e
  storage: runs/tune/tune-mpc-cb6dc6d98e.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 6 scenarios)
  objective: iqm of the normalized score (bound / settling time, 0 when censored or
    failed) over the tuning split's episodes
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
  trials_complete: 33
  trials_pruned: 27
  trials_failed: 1
  episode_budget: 1800
  episode_budget_note: 60 trials x 30 scenarios x 1 variant(s); pruned trials stop
    early
  episodes_run: 1152
  episodes_run_this_session: 840
  best_trial: 57
  best_value: 0.9596632660415882
  best_settled_share: 1.0
  designed_value: 0.8770569927860477
  designed_settled_share: 1.0
  trials_time_s: 499.3
  wall_time_this_session_s: 180.7
  git_commit: cfb4c587775a2ef786e625d1d465e56f2673b2d7
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune.yaml
  - --controller
  - mpc
  - --workers
  - '2'
  cpus: 2
