# pipealign tune's output for pid_pbvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: pid_pbvs
params:
  gains: manual
  kp: 5.949260504140248
search:
  structure: P
  kp: 5.949260504140248
study:
  name: tune_suite-pid_pbvs-cc80b75ba5
  storage: runs/tune/tune_suite-pid_pbvs-cc80b75ba5.db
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
  split_config_hash: 0a82624e8323905c
  trials: 60
  trials_complete: 28
  trials_pruned: 32
  trials_failed: 0
  episode_budget: 2880
  episode_budget_note: 60 trials x 6 scenarios x 8 variant(s); pruned trials stop
    early
  episodes_run: 1856
  episodes_run_this_session: 1904
  best_trial: 59
  best_value: 0.923490375268123
  best_settled_share: 0.7708333333333334
  designed_value: 0.7232024073453509
  designed_settled_share: 0.8333333333333334
  trials_time_s: 56.9
  wall_time_this_session_s: 70.2
  git_commit: 0271d27fd27d5ac350cdb8f4ddea3937117d501e
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - pid_pbvs
  - --workers
  - '2'
  - --no-progress
  cpus: 2
