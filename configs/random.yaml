# 100 seeded random offsets (within 300 mm) with a random step disturbance each.
include: [parts/env_lunette.yaml, parts/controllers.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 100, master_seed: 2027}
run: {workers: 2, trajectories: first}  # 700 episodes: full trajectories stay in the store
