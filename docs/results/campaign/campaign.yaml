# The documented example (docs/campaigns.md, docs/results/campaign/): five laws on the same
# 60 random ISO 8608 roads (classes A-E, 5-30 m/s) and plants (alpha +-20 %, payload 0-60 kg,
# tau +-10 %), 3 s at 1 kHz with 10 substeps and one period of command delay (the rig's
# pipelined loop), gains rig_1khz. 300 runs; `./rig campaign FILE --out DIR`.
name: laws_on_iso_roads
description: five laws, 60 random roads and plants, 3 s at 1 kHz, one sample of delay
seed: 2026
draws: 60
chunk_draws: 15
timing:
  duration: 3.0
  rate_hz: 1000.0
  substeps: 10
  delay_steps: 1
road:
  profile: iso8608
  iso8608:
    road_class: {choice: [A, B, C, D, E]}
    speed: {uniform: [5.0, 30.0]}
    seed: draw
plant:
  alpha_scale: {uniform: [0.8, 1.2]}
  payload: {uniform: [0.0, 60.0]}
  tau: {uniform: [0.030, 0.0367]}
controller:
  law: {grid: [passive, backstepping, ii, adaptive_ii, adaptive_backstepping]}
  gain_set: rig_1khz
  theta_hat_scale: {uniform: [0.8, 1.2]}
metrics:
  - rms_body_acceleration
  - peak_body_acceleration
  - peak_suspension_travel
  - peak_spool
  - peak_command
  - spool_saturation_time
  - final_theta_hat_error
