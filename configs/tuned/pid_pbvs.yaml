# pipealign tune's output for pid_pbvs: `params` is what a benchmark's `params: tuned`
# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.
controller: pid_pbvs
params:
  gains: manual
  kp: 5.866066554327263
search:
  structure: P
  kp: 5.866066554327263
study:
  name: tune-pid_pbvs-ac6011a220
  storage: runs/tune/tune-pid_pbvs-ac6011a220.db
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
  split_config_hash: ea3903c6f3fca41f
  trials: 60
  trials_complete: 25
  trials_pruned: 35
  trials_failed: 0
  episode_budget: 1800
  episode_budget_note: 60 trials x 30 scenarios x 1 variant(s); pruned trials stop
    early
  episodes_run: 960
  episodes_run_this_session: 990
  best_trial: 59
  best_value: 0.9611358855889709
  best_settled_share: 1.0
  designed_value: 0.7212764007097314
  designed_settled_share: 1.0
  trials_time_s: 118.2
  wall_time_this_session_s: 149.7
  git_commit: 773db8fc9305f78209ef89dd35808936d515d644
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune.yaml
  - --controller
  - pid_pbvs
  - --workers
  - '2'
  cpus: 2
