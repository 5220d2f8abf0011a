# Pure PPO on the settle reward with the fine-error potential (issue 40): ppo_suite_fast.yaml's
# world, families (every scored task of the tuning split, the 80 ms camera among them), features
# and reward, plus the potential -2 log(1 + |e| / 0.2 mm) in the shaping (envs/config.py
# settle_potential: it goes on pulling inside the 1 mm band, where the settle reward is flat;
# potential-based, so it changes no policy's rank), and ten epochs of minibatches of 2,048 a
# rollout (80 gradient steps per 16,384 env steps, 8 before). No classical law or teacher runs
# inside: a pure entry. Chosen on one pilot seed's tuning-split curve each (docs/training.md):
# ppo_suite_fast.yaml as it is and with the fine potential alone both peaked near 1.5M steps and
# fell back; with the potential and the extra gradient steps the curve held. 4M steps a seed.
# Train: pipealign train configs/ppo_suite_settle.yaml  ->  runs/train/ppo_suite_settle/seed<N>/
include: [ppo_suite_fast.yaml]
name: ppo_suite_settle
env:
  reward: {kind: settle, band_mm: 1.0, dwell_s: 1.0, fine_weight: 2.0, fine_mm: 0.2}
ppo: {batch_size: 2048, n_epochs: 10}
train: {total_timesteps: 4000000}
