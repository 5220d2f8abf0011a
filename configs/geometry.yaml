# Pipe diameters from 600 to 1600 mm and 180/210/240-degree lenses, paper scenario scaled.
include: [parts/env_lunette.yaml, parts/controllers.yaml]
env: {resolution: 960}
scenarios: {kind: random, n: 5, master_seed: 2029, radius_mm: 150, step_radius_mm: 100}
variants:
  - {label: d600-seed, env: {pipe_diameter_mm: 600, laser_distance_mm: 400}}
  - {label: d1220-seed, env: {pipe_diameter_mm: 1220}}
  - {label: d1600-seed, env: {pipe_diameter_mm: 1600}}
  - {label: d1220-equi180, env: {lens: equidistant-180}}
  - {label: d1220-equi210, env: {lens: equidistant-210, laser_distance_mm: 400}}
  - {label: d1220-equi240, env: {lens: equidistant-240, laser_distance_mm: 300}}
run: {workers: 2}
