# pipealign tune's output for ibvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: ibvs
params:
  gain: adaptive
  gain_zero: 6.743913385658865
  gain_inf: 1.1082543608581927
  gain_slope: 0.09920619533839727
search:
  gain_zero: 6.743913385658865
  gain_inf: 1.1082543608581927
  gain_slope: 0.09920619533839727
study:
  name: tune_suite-ibvs-7f0585ddea
  storage: runs/tune/tune_suite-ibvs-7f0585ddea.db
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
  split_config_hash: df89480b51bd62ea
  trials: 60
  trials_complete: 30
  trials_pruned: 90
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
  best_trial: 98
  best_value: 0.9223212883038933
  best_settled_share: 0.7708333333333334
  designed_value: 0.864867932250735
  designed_settled_share: 0.7708333333333334
  trials_time_s: 321.0
  wall_time_this_session_s: 58.7
  git_commit: a9eddf8a4a20f260b60a1cb6131dbd487d8032a7
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ibvs
  - --workers
  - '1'
  - --no-progress
  - --out
  - /tmp/tuned_ibvs.yaml
  cpus: 2
