# PPO for the task suite, on the suite's conditions and fast enough for millions of steps:
# ppo_suite_v2.yaml's recipe (the settle reward, its discount) with parts/suite_training.yaml's
# families (every scored task of the tuning split as it draws it, the 80 ms camera among them)
# and the control period an input (period_feature), the tuned PPO's history and
# hyperparameters (configs/tuned/suite/ppo.yaml), and a learner sized for the batched env: 256
# envs x 64 steps a rollout (16,384 steps), minibatches of 8,192, 4 epochs. docs/performance.md
# has its steps per second on this 2-core machine; docs/training.md the budget.
# Train: pipealign train configs/ppo_suite_fast.yaml  ->  runs/train/ppo_suite_fast/seed<N>/
include: [ppo_suite_v2.yaml, parts/suite_training.yaml]
name: ppo_suite_fast
history: 5
period_feature: true
ppo: {learning_rate: 1.0e-3, n_steps: 64, batch_size: 8192, n_epochs: 4, gae_lambda: 0.95,
      clip_range: 0.1, ent_coef: 0.005, max_grad_norm: 2.0, log_std_init: -0.93}
train: {total_timesteps: 5000000, n_envs: 256, vec_env: batched, eval_freq: 500000,
        checkpoint_freq: 1000000, seeds: [0, 1, 2, 3, 4]}
curve: {config: configs/tune_suite.yaml, every: 500000, scenarios: 2}
