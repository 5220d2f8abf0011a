# pipealign tune's output for ibvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: ibvs
params:
  gain: adaptive
  gain_zero: 6.430132593339081
  gain_inf: 0.6285256694055158
  gain_slope: 0.07235268986082571
search:
  gain_zero: 6.430132593339081
  gain_inf: 0.6285256694055158
  gain_slope: 0.07235268986082571
study:
  name: tune_suite-ibvs-da9a972bf6
  storage: runs/tune/tune_suite-ibvs-da9a972bf6.db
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
  split_config_hash: df89480b51bd62ea
  trials: 60
  trials_complete: 15
  trials_pruned: 45
  trials_failed: 0
  episode_budget: 2880
  episode_budget_note: 60 trials x 6 scenarios x 8 variant(s); pruned trials stop
    early
  episodes_run: 1440
  episodes_run_this_session: 0
  best_trial: 51
  best_value: 0.921238429576081
  best_settled_share: 0.7708333333333334
  designed_value: 0.864867932250735
  designed_settled_share: 0.7708333333333334
  trials_time_s: 74.9
  wall_time_this_session_s: 10.3
  git_commit: 0271d27fd27d5ac350cdb8f4ddea3937117d501e
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ibvs
  - --workers
  - '2'
  - --no-progress
  - --out
  - /tmp/tuned_ibvs.yaml
  cpus: 2
