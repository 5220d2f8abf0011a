# Teaching by showing, offered to every controller that can use it: each classical controller
# with the suite's tuned parameters, as is and taught at the aligned pose before the episode
# (PID-PBVS and MPC take the centre measured there as their set-point, IBVS the features as its
# s*), on the suite's rotated rigs (camera and laser rotated, 0.5 deg std per angle, the ideal
# geometry assumed) and on straight ones, where teaching must cost nothing. 30 scenarios of its
# own split (master seed 2041). The suite's rotated-rig task is this one without the teaching.
#   pipealign bench configs/teaching.yaml   ->  results/teaching/
include: [parts/env_lunette.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 30, master_seed: 2041}
controllers:
  - {name: pid_pbvs, params: tuned, tuned_set: suite}
  - {name: pid_pbvs, params: tuned, tuned_set: suite, label: pid_pbvs.tuned-taught, config: {setpoint: taught}}
  - {name: ibvs, params: tuned, tuned_set: suite}
  - {name: ibvs, params: tuned, tuned_set: suite, label: ibvs.tuned-taught, config: {desired: taught}}
  - {name: mpc, params: tuned, tuned_set: suite}
  - {name: mpc, params: tuned, tuned_set: suite, label: mpc.tuned-taught, config: {setpoint: taught}}
variants:
  - label: straight-rig
    purpose: random offsets within 300 mm and a step within 200 mm on a rig as designed; teaching must not hurt
  - label: rotated-rig
    purpose: camera and laser rotated (0.5 deg std per angle), the ideal geometry assumed; only a taught entry can see the bias
    conditions: {seed: 10, misalignment_deg: 0.5}
run: {workers: 2, baseline: pid_pbvs.tuned, trajectories: first, report: suite, bootstrap_samples: 5000}
