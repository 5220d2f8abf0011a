# Calibration in the loop: on rigs whose camera and laser are rotated, PID-PBVS with the ideal
# geometry assumed (uncalibrated), PID-PBVS after a single-snapshot calibration on the target
# (envs/calibration.py), and IBVS taught s* at the aligned pose (needs no calibration), on the
# same scenarios. The steady-state error is against the true pipe axis.
include: [parts/env_lunette.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 10, master_seed: 2031}
controllers:
  - {name: pid_pbvs}
  - {name: ibvs, label: ibvs_taught, config: {desired: taught}}
variants:
  - label: rig-a-uncalibrated
    faults: [{kind: misalignment, camera_rotation_deg: [2.0, -1.5, 1.0], laser_pitch_deg: 3.0, laser_roll_deg: -2.0}]
  - label: rig-a-calibrated
    env: {calibration: snapshot}
    faults: [{kind: misalignment, camera_rotation_deg: [2.0, -1.5, 1.0], laser_pitch_deg: 3.0, laser_roll_deg: -2.0}]
  - label: rig-b-uncalibrated
    faults: [{kind: misalignment, camera_rotation_deg: [-4.0, 3.5, -2.5], laser_pitch_deg: -4.5, laser_roll_deg: 4.0, laser_distance_error_mm: 15.0}]
  - label: rig-b-calibrated
    env: {calibration: snapshot}
    faults: [{kind: misalignment, camera_rotation_deg: [-4.0, 3.5, -2.5], laser_pitch_deg: -4.5, laser_roll_deg: 4.0, laser_distance_error_mm: 15.0}]
run: {workers: 2, baseline: pid_pbvs, trajectories: first}
