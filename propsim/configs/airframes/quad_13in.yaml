name: quad_13in
description: "heavy survey quad, 13x4.4 in two-blade props, 2.8 kg, body microphone, open air"
mass_kg: 2.8
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.33
  height_m: 0.03
propeller:
  diameter_in: 13.0
  pitch_in: 4.4
  blades: 2
  thrust_coefficient: 0.11
  harmonic_decay: 10.0
motor:
  poles: 24
  tone_level_db: -24.0
  pwm_hz: 1200.0
  pwm_level_db: -38.0
thrust:
  low: 0.8
  medium: 1.0
  high: 1.25
damage:
  prop_a_in: 11.18
  prop_b_in: 12.48
  imbalance_db: 0.0
microphone:
  mount: body
  position_m: [0.0, 0.08, -0.06]
  jitter_m: 0.01
environment:
  kind: free_field
  altitude_m: [1.0, 3.0]
background:
  snr_db: [8.0, 22.0]
  colour: pink
variation:
  rotor_spread_pct: 1.0
  rpm_wander_pct: 0.5
  wind_pct: [0.0, 0.8]
  harmonic_jitter_db: 2.0
  residual_imbalance_db: [-45.0, -32.0]
  broadband_db: [-16.0, -6.0]
  level_dbfs: [-30.0, -16.0]
