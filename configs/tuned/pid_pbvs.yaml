# pipealign tune's output for pid_pbvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: pid_pbvs
params:
  gains: manual
  kp: 5.933056743133527
search:
  structure: P
  kp: 5.933056743133527
study:
  name: tune-pid_pbvs-b03afe5862
  storage: /tmp/tunestoreA/tune-pid_pbvs-b03afe5862.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 10
  pruner: median (after 5 trials, per batch of 6 scenarios)
  objective: the mean over the tasks of each task's iqm of the normalized score (bound
    / settling time, or a tracking task's share of the disturbance rejected; 0 when
    censored or failed) over its episodes of the tuning split
  tuning_split:
    master_seed: 1717
    scenarios: 30
    radius_mm: 300.0
    step_radius_mm: 200.0
    variants: 1
    evaluation_master_seed: 2027
  config: tune
  split_config_hash: ea3903c6f3fca41f
  trials: 60
  trials_complete: 44
  trials_pruned: 80
  trials_failed: 0
  episode_budget: 1800
  episode_budget_note: 60 trials x 30 scenarios x 1 variant(s); pruned trials stop
    early
  episodes_run: 1800
  budget: steps
  steps_budget: 1080000
  steps_run: 1080000
  budget_note: trials run until the executed env steps reach the budget (the last
    trial finishes); a pruned trial counts what it ran
  episodes_run_this_session: 1830
  best_trial: 73
  best_value: 0.9626064858798056
  best_settled_share: 1.0
  designed_value: 0.7212764007097314
  designed_settled_share: 1.0
  trials_time_s: 114.8
  wall_time_this_session_s: 143.4
  git_commit: 67cdbc6f954b4761a6ecef62c2e2377a797d6878
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune.yaml
  - --controller
  - pid_pbvs
  - --out
  - /tmp/tunedA/pid_pbvs.yaml
  - --store
  - /tmp/tunestoreA
  - --no-progress
  cpus: 2
