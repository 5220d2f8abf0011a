# The learned baseline's ablation: what each remedy buys on the two tasks where the memoryless
# PPO lost most, latency and plant mismatch (the suite's own tasks, scenarios and evaluation split:
# keep_variants keeps them of suite.yaml). The rows: the memoryless PPO (ppo_suite.yaml), PPO with
# 8 frames of history (ppo_suite_history.yaml, untuned), PPO with history tuned (the suite's former
# entry, ppo_suite_tuned.yaml), RecurrentPPO (recurrent_ppo_suite.yaml) and SAC with history tuned
# (sac_suite_tuned.yaml), beside the best tuned classical entry, MPC; then issue 40's remedies
# one at a time: the tuned SAC with plain tanh (sac_suite_tuned_tanh.yaml: the squashing), the
# suite's conditions, the period input and the fast learner with the old reward
# (ppo_suite_fast_measured.yaml), the same with the settle reward (ppo_suite_fast.yaml: the
# reward), that with the fine-error potential and ten times the gradient steps (the suite's former
# ppo.settle, ppo_suite_settle.yaml), the same trained on the old distribution
# (ppo_suite_settle_old_conditions.yaml: the conditions), the same with twice the steps
# (ppo_suite_settle_8m.yaml: the budget), that without the entropy bonus
# (ppo_suite_settle_8m_noent.yaml: the action noise held; the suite's pure PPO, seeds 0-2 here),
# and the residual on the tuned PID-PBVS (the suite's ppo_residual.pid-tuned, ppo_residual.yaml);
# each row over its seeds.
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
  - {name: sac, label: sac.tanh, training_seeds: [0, 1, 2], config: {models_dir: results/models/sac_suite_tuned_tanh}}
  - {name: ppo, label: ppo.fast-measured, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_fast_measured}}
  - {name: ppo, label: ppo.fast, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_fast}}
  - {name: ppo, label: ppo.settle, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_suite_settle}}
  - {name: ppo, label: ppo.settle-old-conditions, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_settle_old_conditions}}
  - {name: ppo, label: ppo.settle-8m, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_settle_8m}}
  - {name: ppo, label: ppo.settle-8m-noent, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_suite_settle_8m_noent}}
  - {name: ppo_residual, label: ppo_residual.pid-tuned, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_residual}}
run: {baseline: ppo.memoryless}
