# pipealign tune's output for the ppo recipe: a training config's `tuned:` lays `params` over its recipe
kind: recipe
algorithm: ppo
controller: ppo
recipe: configs/ppo_suite_history.yaml
params:
  history: 5
  ppo:
    gamma: 0.99
    learning_rate: 0.0011392599457051111
    net_arch:
    - 64
    - 64
    batch_size: 256
    n_steps: 512
    n_epochs: 10
    gae_lambda: 0.95
    clip_range: 0.1
    ent_coef: 0.005449040746673178
    max_grad_norm: 2.0
    log_std_init: -0.9266055165255817
search:
  net_arch: small
  history: 5
  gamma: 0.99
  learning_rate: 0.0011392599457051111
  batch_size: 256
  n_steps: 512
  n_epochs: 10
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.005449040746673178
  max_grad_norm: 2.0
  log_std_init: -0.9266055165255817
study:
  name: tune_suite-ppo-20da8f7123
  storage: /tmp/tune30/tune_suite-ppo-20da8f7123.db
  sampler: TPE
  sampler_seed: 0
  startup_trials: 5
  pruner: median (after 3 trials), on the score of the split's first 2 scenarios every
    100000 steps
  objective: the mean over the tuning split's tasks of each task's IQM of the normalized
    score, as for the classical controllers
  config: tune_suite
  tuning_split:
    master_seed: 1818
    scenarios: 6
  budget_steps: 4000000
  trial_steps: 400000
  steps_run: 4009984
  trials: 10
  trials_complete: 10
  trials_pruned: 0
  trials_fail: 0
  trials_time_s: 3022.0
  wall_time_this_session_s: 3022.3
  recipe_value: 0.09125902951702214
  best_trial: 8
  best_value: 0.37244525272882517
  best_settled_share: 0.375
  git_commit: 9d9092cc9c95d6c004e36e0b2dc8cb4ce2763507
  git_dirty: false
  command_line:
  - pipealign
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ppo
  - --recipe
  - configs/ppo_suite_history.yaml
  - --out
  - /tmp/tuned30/ppo.yaml
  - --store
  - /tmp/tune30
  cpus: 2
