# pipealign tune's output for the sac recipe: a training config's `tuned:` lays `params` over its recipe
kind: recipe
algorithm: sac
controller: sac
recipe: configs/sac_suite.yaml
params:
  history: 8
  sac:
    gamma: 0.95
    learning_rate: 0.002088878600244037
    net_arch:
    - 128
    - 128
    batch_size: 256
    buffer_size: 300000
    learning_starts: 10000
    train_freq: 8
    gradient_steps: 8
    tau: 0.005
    log_std_init: -1.0780240382088606
search:
  net_arch: medium
  history: 8
  gamma: 0.95
  learning_rate: 0.002088878600244037
  train_freq: 8
  batch_size: 256
  buffer_size: 300000
  learning_starts: 10000
  tau: 0.005
  log_std_init: -1.0780240382088606
study:
  name: tune_suite-sac-6a542e4149
  storage: /tmp/tune30/tune_suite-sac-6a542e4149.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 5
  pruner: median (after 3 trials), on the score of the split's first 2 scenarios every
    50000 steps
  objective: the mean over the tuning split's tasks of each task's IQM of the normalized
    score, as for the classical controllers
  config: tune_suite
  tuning_split:
    master_seed: 1818
    scenarios: 6
  budget_steps: 1200000
  trial_steps: 150000
  steps_run: 1200048
  trials: 9
  trials_complete: 6
  trials_pruned: 3
  trials_fail: 0
  trials_time_s: 3790.9
  wall_time_this_session_s: 3791.1
  recipe_value: 0.06561279106066563
  best_trial: 3
  best_value: 0.5596530952382476
  best_settled_share: 0.5972222222222222
  git_commit: 9d9092cc9c95d6c004e36e0b2dc8cb4ce2763507
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - sac
  - --recipe
  - configs/sac_suite.yaml
  - --out
  - /tmp/tuned30/sac.yaml
  - --store
  - /tmp/tune30
  cpus: 2
