# The next budget of the suite's pure PPO: ppo_suite_settle_8m_noent.yaml run on to 12M steps. Each
# seed resumes from its committed 8M model (results/models/ppo_suite_settle_8m_noent/seed<N>/:
# the policy, Adam's state and the observation statistics; the rate is constant, so the run goes on
# as one uninterrupted run would, on fresh draws of the same training families), and its learning
# curve covers 8M to 12M (the first 8M are the 8M run's). The 8M seeds' curves were still rising
# (seed 0: 0.62 at 4M, 0.65 at 4.5M, 0.68 at 8M).
# Train: pipealign train configs/ppo_suite_settle_12m_noent.yaml  ->  runs/train/ppo_suite_settle_12m_noent/seed<N>/
include: [ppo_suite_settle_8m_noent.yaml]
name: ppo_suite_settle_12m_noent
train: {total_timesteps: 12000000,
        resume_from: 'results/models/ppo_suite_settle_8m_noent/seed{seed}/model.zip'}
