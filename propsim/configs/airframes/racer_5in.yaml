name: racer_5in
description: "250-class racing quad, 5x4.3 in three-blade props, 0.45 kg, open air"
mass_kg: 0.45
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.11
  height_m: 0.03
propeller:
  diameter_in: 5.0
  pitch_in: 4.3
  blades: 3
  thrust_coefficient: 0.13
  harmonic_decay: 8.0
motor:
  poles: 14
  tone_level_db: -24.0
  pwm_hz: 3000.0
  pwm_level_db: -38.0
thrust:
  low: 0.9
  medium: 1.3
  high: 2.0
damage:
  prop_a_in: 4.3
  prop_b_in: 4.8
  imbalance_db: 0.0
microphone:
  mount: body
  position_m: [0.0, 0.03, -0.02]
  jitter_m: 0.01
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
