# pipealign tune's output for pid_pbvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: pid_pbvs
params:
  gains: manual
  kp: 6.4629010704802266
  ki: 0.43356886604550543
  kd: 0.04650871512861553
  derivative_filter_s: 0.047045307150934974
search:
  structure: PID
  kp: 6.4629010704802266
  ki: 0.43356886604550543
  kd: 0.04650871512861553
  derivative_filter_s: 0.047045307150934974
study:
  name: tune_suite-pid_pbvs-7500034cbc
  storage: runs/tune/tune_suite-pid_pbvs-7500034cbc.db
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
  split_config_hash: 0a82624e8323905c
  trials: 60
  trials_complete: 39
  trials_pruned: 64
  trials_failed: 0
  episode_budget: 2880
  episode_budget_note: 60 trials x 6 scenarios x 8 variant(s); pruned trials stop
    early
  episodes_run: 2896
  budget: steps
  steps_budget: 1728000
  steps_run: 1737600
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 2944
  best_trial: 71
  best_value: 0.9344143232462055
  best_settled_share: 0.8125
  designed_value: 0.7232024073453509
  designed_settled_share: 0.8333333333333334
  trials_time_s: 323.1
  wall_time_this_session_s: 412.0
  git_commit: b4f497e7a36616ef77533e3bca31880d75f1e060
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
