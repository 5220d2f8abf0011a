# The paper's experiment (docs/seed.md): start at (-300, -250) mm, a step to (200, -150) mm at
# mid-episode; one noiseless run and 20 seeded noisy runs, full image pipeline at 1920 px.
include: [parts/env_lunette.yaml, parts/controllers.yaml]
scenarios: {kind: paper, noisy_runs: 20, master_seed: 2026}
run: {workers: 2}
