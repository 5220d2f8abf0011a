# The learned baseline's ablation: what each remedy buys on the two tasks where the memoryless
# PPO lost most, latency and plant mismatch (the suite's own tasks, scenarios and evaluation split:
# keep_variants keeps them of suite.yaml). The rows: the memoryless PPO (ppo_suite.yaml), PPO with
# 8 frames of history (ppo_suite_history.yaml, untuned), PPO with history tuned (the suite's entry,
# ppo_suite_tuned.yaml), RecurrentPPO (recurrent_ppo_suite.yaml) and SAC with history tuned
# (sac_suite_tuned.yaml), beside the best tuned classical entry, MPC; each row over its seeds.
#   pipealign bench configs/ablation_learned.yaml   ->  results/ablation_learned/
include: [suite.yaml]
keep_variants: [latency, plant-mismatch]
controllers:
  - {name: mpc, params: tuned, tuned_set: suite}
  - {name: ppo, label: ppo.memoryless, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_suite}}
  - {name: ppo, label: ppo.history, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_history}}
  - {name: ppo, label: ppo.history-tuned, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_suite_tuned}}
  - {name: recurrent_ppo, label: recurrent_ppo, training_seeds: [0, 1, 2], config: {models_dir: results/models/recurrent_ppo_suite}}
  - {name: sac, label: sac.history-tuned, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/sac_suite_tuned}}
run: {baseline: ppo.memoryless}
