# A residual policy on the tuned PID-PBVS (controllers/residual.py): PPO learns a correction of
# at most half the speed limit on the tuned law's command (configs/tuned/suite/pid_pbvs.yaml, the
# suite's tuning split), the same features, reward (settle), families and learner as
# ppo_suite_fast.yaml. The action layer starts at zero, so training starts from the law's own
# score; the exploration starts small (std 0.1 of the bound) for the same reason. Not a pure
# learned entry: the law runs inside it (controller ppo_residual).
# Train: pipealign train configs/ppo_residual.yaml  ->  runs/train/ppo_residual/seed<N>/
include: [ppo_suite_fast.yaml]
name: ppo_residual
residual: {controller: pid_pbvs, tuned: configs/tuned/suite/pid_pbvs.yaml, bound: 0.5}
ppo: {ent_coef: 0.0, log_std_init: -2.3}
# 3M steps a seed: one seed's learning curve on the tuning split was flat from 1M (0.706 at 1M,
# 0.704 at 2.5M, the law alone 0.699 on the same 24 episodes).
train: {total_timesteps: 3000000}
