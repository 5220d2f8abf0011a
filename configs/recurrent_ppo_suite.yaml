# RecurrentPPO (sb3-contrib) for the task suite, the ablation's recurrent row: ppo_suite.yaml's
# world, conditions, reward and PPO hyperparameters, the memoryless features (history 0: the
# LSTM is the memory) and an LSTM of 64 units in front of the [64, 64] heads (sb3-contrib's
# MlpLstmPolicy, a plain, not a symmetric, network). Each rollout of 4 x 512 steps is one
# minibatch of whole sequences (batch 2048): with ppo_suite's 256 the LSTM's updates made it
# 30 times slower than PPO (about 70 steps/s on one core); so it is about 300 steps/s, a tenth
# of PPO's, as sb3-contrib's maintainers warn. 300k steps: the memoryless PPO's returns level
# off by 350k.
# Train: pipealign train configs/recurrent_ppo_suite.yaml  ->  runs/train/recurrent_ppo_suite/seed<N>/
include: [ppo_suite.yaml]
name: recurrent_ppo_suite
algorithm: recurrent_ppo
ppo: {batch_size: 2048}
recurrent: {lstm_hidden_size: 64, n_lstm_layers: 1}
train: {total_timesteps: 300000}
