# pipealign tune's output for pid_pbvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: pid_pbvs
params:
  gains: manual
  kp: 4.838398082670377
search:
  structure: P
  kp: 4.838398082670377
study:
  name: tune_suite-pid_pbvs-ccffae9110
  storage: /tmp/tunestoreA/tune_suite-pid_pbvs-ccffae9110.db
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
  split_config_hash: a2afcfd1ccd9a2ed
  trials: 45
  trials_complete: 30
  trials_pruned: 45
  trials_failed: 0
  episode_budget: 3240
  episode_budget_note: 45 trials x 6 scenarios x 12 variant(s); pruned trials stop
    early
  episodes_run: 3240
  budget: steps
  steps_budget: 1822500
  steps_run: 1822500
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 3312
  best_trial: 47
  best_value: 0.7101165723494511
  best_settled_share: 0.7638888888888888
  designed_value: 0.5274484680932429
  designed_settled_share: 0.6666666666666666
  trials_time_s: 172.6
  wall_time_this_session_s: 241.0
  git_commit: 67cdbc6f954b4761a6ecef62c2e2377a797d6878
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - pid_pbvs
  - --out
  - /tmp/tunedA/suite_pid_pbvs.yaml
  - --store
  - /tmp/tunestoreA
  - --no-progress
  cpus: 2
