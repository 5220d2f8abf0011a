# PPO trained in 2 minutes a seed (configs/ppo_fast.yaml, results/models/ppo_fast/) against the
# shipped policy (configs/ppo.yaml, results/models/ppo/) on random.yaml's scenarios and images.
include: [random.yaml]
controllers:
  - {name: ppo, training_seeds: [0, 1, 2]}
  - {name: ppo, label: ppo.fast, training_seeds: [0, 1, 2], config: {models_dir: results/models/ppo_fast}}
run: {workers: 2, baseline: ppo, trajectories: first}
