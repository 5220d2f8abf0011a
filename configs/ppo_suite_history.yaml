# PPO for the task suite with a feature history: ppo_suite.yaml's recipe, conditions and
# 800k steps, the policy seeing the last 8 frames (measured centre, previous command, validity,
# age) behind the current one. 8 is the training conditions' largest latency (4 steps) plus their
# largest command delay (2) plus one and a spare: the commands still in flight are in its state,
# which makes the delayed MDP Markov again (controllers/ppo_features.py). The ablation's "PPO with
# history" row; its tuning section is the PPO study's:
#   pipealign tune configs/tune_suite.yaml --controller ppo --recipe configs/ppo_suite_history.yaml
#   -> configs/tuned/suite/ppo.yaml (trials of 400k steps: a final seed in under 5 minutes)
# Train: pipealign train configs/ppo_suite_history.yaml  ->  runs/train/ppo_suite_history/seed<N>/
include: [ppo_suite.yaml]
name: ppo_suite_history
history: 8
tuning: {budget_steps: 4000000, trial_steps: 400000, report_every: 100000, report_scenarios: 2}
