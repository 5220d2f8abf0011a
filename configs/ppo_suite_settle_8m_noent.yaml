# ppo_suite_settle_8m.yaml (the suite's ppo.settle with 8M steps, a constant rate) without the
# entropy bonus. At 0.005 the bonus keeps raising the policy's action noise where the reward's
# gradient is flat (SB3's train/std grew by half from 1M to 8M steps), and the 8M seeds'
# tuning-split curves fell back after 4M; without it the noise is moved by the reward alone.
# Chosen on those curves, the tuning split only.
# Train: pipealign train configs/ppo_suite_settle_8m_noent.yaml  ->  runs/train/ppo_suite_settle_8m_noent/seed<N>/
include: [ppo_suite_settle_8m.yaml]
name: ppo_suite_settle_8m_noent
ppo: {ent_coef: 0.0}
