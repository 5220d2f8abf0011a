# RecurrentPPO (sb3-contrib) for the task suite, the ablation's recurrent row: ppo_suite.yaml's
# world, conditions, reward and PPO hyperparameters, the memoryless features (history 0: the
# LSTM is the memory) and an LSTM of 64 units in front of the [64, 64] heads (sb3-contrib's
# MlpLstmPolicy, a plain, not a symmetric, network). 400k steps, the tuned PPO's length: a
# recurrent policy steps at about a tenth of PPO's rate, so the same steps take longer.
# Train: pipealign train configs/recurrent_ppo_suite.yaml  ->  runs/train/recurrent_ppo_suite/seed<N>/
include: [ppo_suite.yaml]
name: recurrent_ppo_suite
algorithm: recurrent_ppo
recurrent: {lstm_hidden_size: 64, n_lstm_layers: 1}
train: {total_timesteps: 400000}
