# pipealign tune's output for ibvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: ibvs
params:
  gain: adaptive
  gain_zero: 3.531918719857429
  gain_inf: 4.839459351631904
  gain_slope: 0.031260917703583115
search:
  gain_zero: 3.531918719857429
  gain_inf: 4.839459351631904
  gain_slope: 0.031260917703583115
study:
  name: tune_suite-ibvs-285224987c
  storage: /tmp/tunestoreA/tune_suite-ibvs-285224987c.db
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
  split_config_hash: 1c8fd97a432a0e45
  trials: 45
  trials_complete: 24
  trials_pruned: 61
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
  best_trial: 65
  best_value: 0.7101203491262299
  best_settled_share: 0.7638888888888888
  designed_value: 0.696495874815361
  designed_settled_share: 0.7638888888888888
  trials_time_s: 328.3
  wall_time_this_session_s: 369.8
  git_commit: 67cdbc6f954b4761a6ecef62c2e2377a797d6878
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ibvs
  - --out
  - /tmp/tunedA/suite_ibvs.yaml
  - --store
  - /tmp/tunestoreA
  - --no-progress
  cpus: 2
