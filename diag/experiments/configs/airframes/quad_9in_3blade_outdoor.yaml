# quad_9in_3blade flown outdoors for transfer.yaml: open air, a noisier background (0 to 10 dB SNR)
# and a drawn recorder chain. Same rotors, blades and size as propsim's quad_9in_3blade, so the
# fleet family, which excludes quad_9in_3blade, never holds anything like it.
name: quad_9in_3blade_outdoor
description: 600 g-class 9 in three-blade quad, body microphone, indoors
mass_kg: 1.1
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.2
  height_m: 0.03
propeller:
  diameter_in: 9.0
  pitch_in: 4.5
  blades: 3
  thrust_coefficient: 0.12
  harmonic_decay: 8.0
motor:
  poles: 14
  tone_level_db: -24.0
  pwm_hz: 2000.0
  pwm_level_db: -38.0
thrust:
  low: 0.8
  medium: 1.0
  high: 1.25
damage:
  prop_a_in: 7.74
  prop_b_in: 8.64
  imbalance_db: 0.0
microphone:
  mount: body
  position_m:
  - 0.0
  - 0.05
  - -0.04
  jitter_m: 0.01
environment:
  kind: free_field
  altitude_m:
  - 2.0
  - 6.0
background:
  snr_db:
  - 0.0
  - 10.0
  colour: white
variation:
  rotor_spread_pct: 1.0
  rpm_wander_pct: 0.5
  wind_pct:
  - 0.0
  - 0.2
  harmonic_jitter_db: 2.0
  residual_imbalance_db:
  - -45.0
  - -32.0
  broadband_db:
  - -16.0
  - -6.0
  level_dbfs:
  - -30.0
  - -16.0
recording: {}
