# Each factor swept on the same 10 random scenarios: noise, calibration error, dropped frames,
# occlusion, glare, backlash, latency.
include: [parts/env_lunette.yaml, parts/controllers.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 10, master_seed: 2028}
variants:
  - {label: nominal}
  - {label: noise-x2, env: {render: {noise_sigma: 5.0}}}
  - {label: noise-x4, env: {render: {noise_sigma: 10.0}}}
  - {label: camera-tilt-1deg, faults: [{kind: misalignment, camera_rotation_deg: [1.0, 0.5, 0.0]}]}
  - {label: laser-pitch-2deg, faults: [{kind: misalignment, laser_pitch_deg: 2.0}]}
  - {label: dropped-20pct, faults: [{kind: dropped_frames, probability: 0.2, seed: 1}]}
  - {label: occlusion-90deg, faults: [{kind: occlusion, arc_deg: [225.0, 315.0]}]}
  - {label: glare-8, faults: [{kind: glare, spots: 8}]}
  - {label: backlash-1mm, env: {lunette: {backlash_mm: 1.0}}}
  - {label: latency-plus-2, faults: [{kind: extra_latency, steps: 2}]}
run: {workers: 2, trajectories: first}  # 700 episodes: full trajectories stay in the store
