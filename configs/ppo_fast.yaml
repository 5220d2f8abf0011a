# ppo.yaml's recipe on the native batched env (envs/vector_env.py, train.vec_env: batched):
# the same randomisation, reward, network, learning rate, epochs, 2,048 steps per rollout and
# 800k steps, the rollout gathered by 16 envs x 128 steps instead of 4 x 512 and taken in
# minibatches of 512 instead of 256 (half the gradient steps: SB3's update, not the env, is
# what a step of it costs on one core). About 2 minutes a seed on one core, against ppo.yaml's
# 5-7 (benchmarks/jobs/training.py's run.json has the wall time). configs/random_ppo_fast.yaml
# compares the three seeds with the shipped ones on random.yaml's scenarios.
# Train: pipealign train configs/ppo_fast.yaml  ->  runs/train/ppo_fast/seed<N>/
include: [ppo.yaml]
ppo: {n_steps: 128, batch_size: 512}
train: {vec_env: batched, n_envs: 16}
