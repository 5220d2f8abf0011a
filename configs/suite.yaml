# The task suite: each task a family of seeded scenarios with a stated purpose, every
# controller on the same scenarios of the suite's own split (master seed 2040, shared with no
# other config and never tuned or trained on). Tasks are variants with conditions drawn per
# scenario (envs/world/conditions.py); the tracking tasks score the share of the disturbance's
# motion rejected, the others the time-optimal bound over the settling time. 640 px images.
#   pipealign bench configs/suite.yaml     ->  results/suite/ (summary, discrimination, leaderboard)
include: [parts/env_lunette.yaml]
env: {resolution: 640}
scenarios: {kind: random, n: 30, master_seed: 2040}
controllers:
  - {name: pid_pbvs}
  - {name: pid_pbvs, params: tuned, tuned_set: suite}
  - {name: ibvs, params: tuned, tuned_set: suite}
  - {name: mpc, params: tuned, tuned_set: suite}
  # The learned entries, five training seeds each, each its method's current recipe (the recipes
  # they replace stand in configs/ablation_learned.yaml, with what each remedy bought):
  # pure PPO on the settle reward, trained on every scored task's family, 8M steps without the
  # entropy bonus (configs/ppo_suite_settle_8m_noent.yaml): no study, a fixed recipe chosen on
  # tuning-split curves, none on this split.
  - {name: ppo, label: ppo.settle-8m-noent, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_suite_settle_8m_noent}}
  # SAC with history, tuned by its study on tune_suite's split (configs/tuned/suite/sac.yaml): the
  # only SAC, trained on the old reward and conditions; no SAC recipe on the settle reward yet.
  - {name: sac, label: sac.suite-tuned, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/sac_suite_tuned}}
  # PPO's bounded correction on the tuned PID-PBVS (configs/ppo_residual.yaml): not a pure
  # learned entry, the law runs inside it; the same observations as every other entry.
  - {name: ppo_residual, label: ppo_residual.pid-tuned, training_seeds: [0, 1, 2, 3, 4], config: {models_dir: results/models/ppo_residual}}
variants:
  - label: nominal
    purpose: random offsets within 300 mm and a step within 200 mm (random.yaml's task on its own split)
    kept_because: the reference task - every other task is this one plus a condition, so each condition's cost is read against it
  - label: plant-mismatch
    purpose: the true lunette drawn per episode, the controllers keeping the nominal model
    conditions: {seed: 2, tau_scale: [0.5, 3.0], speed_limit_scale: [0.8, 1.2], motor_gain: [0.85, 1.15], command_delay_steps: [0, 2]}
    kept_because: the only task that draws the true lunette (speed-loop lag, speed limit, gain, delay) away from the model every entry is given, and nothing else
  - label: vibration
    purpose: the support vibrating at 0.2-4 Hz (log-uniform) by 0.5-10 mm plus a random walk; scored on tracking
    score: tracking
    kept_because: rejecting a vibrating support is what a servo loop is for; its scores spread over a 20-fold span of frequencies, and it ranks the entries unlike the settling tasks (its rank agreement in the leaderboard)
    conditions: {seed: 3, vibration_hz: [0.2, 4.0], vibration_mm: [0.5, 10.0], vibration_spacing: log, random_walk_mm_per_sqrt_s: [0.0, 2.0]}
  - label: ramp
    purpose: the support drifting at 1-20 mm/s all episode; scored on tracking
    score: tracking
    kept_because: a drifting support is the commonest disturbance of a real line; it ranks the entries unlike any other task (its rank agreement in the leaderboard) - integral action, which the designed PID has, is what it rewards
    conditions: {seed: 4, ramp_mm_s: [1.0, 20.0]}
  - label: latency
    purpose: 0-4 extra frames of measurement latency
    conditions: {seed: 5, latency_steps: [0, 4]}
    kept_because: the only task that varies the measurement's latency alone, what a slower image pipeline or a busier computer adds to a real loop
  - label: actuator
    purpose: backlash 0.5-2 mm, a deadband, stiction, and in half the episodes an axis stalling for 0.5-2 s
    conditions: {seed: 6, backlash_mm: [0.5, 2.0], deadband_mm_s: [0.0, 2.0], stiction_mm_s: [0.0, 3.0], stall_probability: 0.5}
    kept_because: the only task with a real drive's nonlinearities (backlash, deadband, stiction, stalls), which no entry's model holds
  - label: sensing
    purpose: bursts of dropped frames, up to 180 deg of the ring occluded, the laser's power dropping
    conditions: {seed: 7, dropped_bursts: [1, 3], occlusion_deg: [0.0, 180.0], laser_power: [0.3, 0.6]}
    kept_because: the only task with the sensor's failure modes (dropped frames, an occluded ring, a weak laser) - whether the loop rides through missing or degraded measurements
  - label: realistic-world
    purpose: every realism factor on and a perturbed truth lens, the rig commissioned by a lens-refining snapshot calibration
    env: {render: {realism: all}, calibration: snapshot-lens}
    truth_lens: {kind: perturbed, seed: 8}
    kept_because: the only task whose frames carry every realism factor (texture, a weld seam, reflections, speckle, motion blur, compression, a lens off the assumed one) - whether a controller survives the measurement errors the ideal renderer cannot make
  - label: large-offsets
    purpose: offsets of 380-430 mm, near the 450 mm travel limit and the edge of the lens's view
    conditions: {seed: 9, offset_radius_mm: [380.0, 430.0]}
    kept_because: the only task whose starts are near the travel limit and the lens's edge, where an entry that overshoots ends its episode at the limit
  - label: heavy-pipe
    purpose: a heavy pipe, its speed loop's time constant 1-3 s (the controllers' model 1.5 s) and the acceleration limited to 150 mm/s^2; a task the speed limit does not decide
    env: {lunette: {tau_s: 1.5, accel_limit_mm_s2: 150.0}}
    conditions: {seed: 11, tau_scale: [0.667, 2.0]}
    kept_because: no entry yet serves a pipe 20-60 times slower than the nominal with the parameter set that serves the other tasks - MPC, which plans on the model, settles some of them, the fixed-gain laws none - so this is the suite's open problem, not a tie
  - label: low-rate
    purpose: the camera at 12.5 frames per second, the control period tied to it (80 ms, one frame of latency)
    env: {dt_s: 0.08, horizon_steps: 150}
    kept_because: a camera four times slower than the nominal, the test of a slow loop; scored for every entry since a learned entry is trained at both camera rates with the control period in its observation (ppo.settle-8m-noent; an entry trained at 20 ms alone, such as sac.suite-tuned, fails it)
  - label: precision
    purpose: a 0.2 mm settling band instead of 1 mm, with the sensor's real noise (about 0.02 mm std at 640 px); the final approach decides
    band_mm: 0.2
    kept_because: the only task with a band five times narrower than the others' - the final approach and the measurement noise decide, and it ranks the designed PID unlike the other tasks
  - label: hard-rig
    purpose: several conditions at once, as a worn line poses them - a drive 1-3x slower and up to 30 % weaker than the model, 1-3 frames of latency, backlash, a deadband, dropped frames, an occluded arc, 2-4x the noise
    conditions: {seed: 13, tau_scale: [1.0, 3.0], speed_limit_scale: [0.7, 1.0], motor_gain: [0.85, 1.15], latency_steps: [1, 3], backlash_mm: [0.5, 1.5], deadband_mm_s: [0.0, 1.0], dropped_bursts: [0, 2], occlusion_deg: [0.0, 120.0], noise_scale: [2.0, 4.0]}
    kept_because: the conditions combined, as a worn line poses them - whether robustness to each one survives all of them at once
  - label: rotated-rig
    purpose: camera and laser rotated (0.5 deg std per angle), the ideal geometry assumed, no entry calibrated or taught
    conditions: {seed: 10, misalignment_deg: 0.5}
    kept_because: it is the uncalibrated baseline of rotated-rig-calibrated; configs/teaching.yaml teaches every classical entry on the same kind of rig
    role: diagnostic  # decided by construction: a bias no entry is given the information to see
  - label: rotated-rig-calibrated
    purpose: the same rotated rigs after a snapshot calibration on the target
    env: {calibration: snapshot}
    conditions: {seed: 10, misalignment_deg: 0.5}
    kept_because: the check that a snapshot calibration restores the nominal rig - every entry scores here within reach of its nominal score and the task ranks the entries as nominal does (its rank agreement in the leaderboard), so it adds no ranking of its own and stays out of the aggregate; beside rotated-rig it measures what the calibration is worth
    role: diagnostic  # reproduces nominal: scored, it would count nominal twice
run: {workers: 2, baseline: pid_pbvs, trajectories: inspect, report: suite, bootstrap_samples: 5000}
