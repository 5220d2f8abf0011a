# pipealign tune's output for ibvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: ibvs
params:
  gain: adaptive
  gain_zero: 3.308889591928258
  gain_inf: 5.935262508209828
  gain_slope: 0.09170174163290468
search:
  gain_zero: 3.308889591928258
  gain_inf: 5.935262508209828
  gain_slope: 0.09170174163290468
study:
  name: tune-ibvs-cb5495eb34
  storage: runs/tune/tune-ibvs-cb5495eb34.db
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
  split_config_hash: 543e5e1613914d09
  trials: 60
  trials_complete: 22
  trials_pruned: 38
  trials_failed: 0
  episode_budget: 1800
  episode_budget_note: 60 trials x 30 scenarios x 1 variant(s); pruned trials stop
    early
  episodes_run: 888
  episodes_run_this_session: 918
  best_trial: 52
  best_value: 0.9626064858798056
  best_settled_share: 1.0
  designed_value: 0.8612039469348286
  designed_settled_share: 1.0
  trials_time_s: 127.1
  wall_time_this_session_s: 157.0
  git_commit: da8b03f9afa8c6432c9fddadaf748002f7d7e3de
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune.yaml
  - --controller
  - ibvs
  - --workers
  - '2'
  cpus: 2
