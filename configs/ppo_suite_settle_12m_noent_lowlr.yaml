# ppo_suite_settle_12m_noent.yaml at a lower rate: each seed goes on from its committed 8M model at
# 3e-4 (SB3's default) instead of 1e-3, a second phase of a step schedule. At 1e-3 the 8M-12M
# curves of the 12M recipe moved by 0.03-0.05 between points with no trend: update noise, which a
# smaller step should damp. Chosen between on the tuning-split curves.
# Train: pipealign train configs/ppo_suite_settle_12m_noent_lowlr.yaml  ->  runs/train/ppo_suite_settle_12m_noent_lowlr/seed<N>/
include: [ppo_suite_settle_12m_noent.yaml]
name: ppo_suite_settle_12m_noent_lowlr
ppo: {learning_rate: 3.0e-4}
