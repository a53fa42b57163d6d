# A tiny campaign for the tests and CI: 4 laws x 6 draws, 0.3 s at 500 Hz (seconds, not minutes).
name: ci_tiny
description: four laws on random ISO 8608 roads and plants, short runs at a low rate
seed: 7
draws: 6
chunk_draws: 2
timing:
  duration: 0.3
  rate_hz: 500.0
  substeps: 4
  delay_steps: 1
road:
  profile: iso8608
  iso8608:
    road_class: {choice: [A, B, C, D]}
    speed: {uniform: [10.0, 30.0]}
    seed: draw
    fade_in: 0.05
    harmonics: 50
plant:
  alpha_scale: {uniform: [0.9, 1.1]}
  payload: {uniform: [0.0, 40.0]}
controller:
  law: {grid: [passive, backstepping, ii, adaptive_ii]}
  gain_set: rig_1khz
  theta_hat_scale: {uniform: [0.9, 1.1]}
metrics: [rms_body_acceleration, peak_body_acceleration, peak_suspension_travel, settling_time]
