# The suite's pure PPO recipe (ppo_suite_settle_8m_noent.yaml: the settle reward, every scored
# task's family, the control period an input) warm-started by imitation of the tuned MPC
# (configs/tuned/suite/mpc.yaml) with DAgger (benchmarks/jobs/imitation.py): 8 iterations of 300
# batched steps on the recipe's own 256 training envs (614,400 env steps), the first rolled out by
# MPC, the rest by the policy with MPC relabelling its states; then 2M steps of PPO on the settle
# reward, keeping the learning curve's best point (the imitated policy's own among them). Not a
# pure learned entry: MPC taught it (it does not run inside it); the same observations as every
# entry. Chosen on the tuning split's curves only.
# Train: pipealign train configs/ppo_suite_dagger_mpc.yaml --seed N  ->  runs/train/ppo_suite_dagger_mpc/seed<N>/
include: [ppo_suite_settle_8m_noent.yaml]
name: ppo_suite_dagger_mpc
imitation: {teacher: mpc, tuned: configs/tuned/suite/mpc.yaml, iterations: 8, steps: 300, epochs: 6,
            batch_size: 2048, learning_rate: 1.0e-3}
train: {total_timesteps: 2000000}
curve: {keep: best}
