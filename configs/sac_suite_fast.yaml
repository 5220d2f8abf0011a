# SAC for the task suite, on the suite's conditions and fast enough for millions of steps:
# sac_suite_v2.yaml's recipe (the settle reward, the tanh squashing, the symmetric actor) with
# parts/suite_training.yaml's families (every scored task of the tuning split as it draws it,
# the 80 ms camera among them) and the control period an input (period_feature), the tuned
# SAC's history and hyperparameters (configs/tuned/suite/sac.yaml) and a learner sized for the
# batched env: 64 envs, one gradient step of 256 samples per 64 env steps (the tuned run took
# one per 4 env steps: a gradient step, not the env, is what a step of SAC costs, about 13 ms of
# CPU here, mostly fixed per step), so SAC trains on fewer samples per env step and many more
# env steps. docs/performance.md has its steps per second on this machine.
# Train: pipealign train configs/sac_suite_fast.yaml  ->  runs/train/sac_suite_fast/seed<N>/
include: [sac_suite_v2.yaml, parts/suite_training.yaml]
name: sac_suite_fast
history: 8
period_feature: true
sac: {learning_rate: 2.0e-3, net_arch: [128, 128], batch_size: 256, buffer_size: 1000000,
      learning_starts: 10000, train_freq: 1, gradient_steps: 1, tau: 0.005, log_std_init: -1.08}
train: {total_timesteps: 2000000, n_envs: 64, vec_env: batched, eval_freq: 250000,
        checkpoint_freq: 500000, seeds: [0, 1, 2, 3, 4]}
curve: {config: configs/tune_suite.yaml, every: 250000, scenarios: 2}
