name: quad_7in
description: "7 in long-range quad, three-blade props, 0.9 kg, ground microphone"
mass_kg: 0.9
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.16
  height_m: 0.03
propeller:
  diameter_in: 7.0
  pitch_in: 3.5
  blades: 3
  thrust_coefficient: 0.12
  harmonic_decay: 8.0
motor:
  poles: 14
  tone_level_db: -24.0
  pwm_hz: 2400.0
  pwm_level_db: -38.0
thrust:
  low: 0.8
  medium: 1.0
  high: 1.25
damage:
  prop_a_in: 6.02
  prop_b_in: 6.72
  imbalance_db: 0.0
microphone:
  mount: ground
  position_m: [1.5, 0.5, 0.3]
  jitter_m: 0.3
environment:
  kind: free_field
  altitude_m: [1.0, 3.0]
background:
  snr_db: [10.0, 25.0]
  colour: pink
variation:
  rotor_spread_pct: 1.0
  rpm_wander_pct: 0.5
  wind_pct: [0.0, 0.8]
  harmonic_jitter_db: 2.0
  residual_imbalance_db: [-45.0, -32.0]
  broadband_db: [-16.0, -6.0]
  level_dbfs: [-30.0, -16.0]
