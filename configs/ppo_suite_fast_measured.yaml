# The ablation's "reward" row (configs/ablation_learned.yaml): ppo_suite_fast.yaml with the old
# reward, `measured` (configs/ppo.yaml: on the measured error, a bonus inside 0.25 mm, no dwell,
# no failure's cost) and its discount, 0.98, in place of the settle reward and 0.995: the same
# conditions (every scored task's family, the 80 ms camera, the period input), history, learner
# (the batched env, 16,384-step rollouts) and 5M-step budget. Against ppo_suite_fast.yaml it
# isolates what the settle reward bought. A reward cannot be taken out of an include (parts
# merge), so this file includes ppo_suite.yaml, as ppo_suite_v2.yaml does, and repeats
# ppo_suite_fast.yaml's own keys below; tests/test_training_config.py checks that the two
# differ in nothing but the reward, the discount, the name and the seeds.
# Train: pipealign train configs/ppo_suite_fast_measured.yaml  ->  runs/train/ppo_suite_fast_measured/seed<N>/
include: [ppo_suite.yaml, parts/suite_training.yaml]
name: ppo_suite_fast_measured
history: 5
period_feature: true
ppo: {learning_rate: 1.0e-3, n_steps: 64, batch_size: 8192, n_epochs: 4, gae_lambda: 0.95,
      clip_range: 0.1, ent_coef: 0.005, max_grad_norm: 2.0, log_std_init: -0.93}
train: {total_timesteps: 5000000, n_envs: 256, vec_env: batched, eval_freq: 500000,
        checkpoint_freq: 1000000, seeds: [0, 1, 2]}
curve: {config: configs/tune_suite.yaml, every: 500000, scenarios: 2}
