name: octo_15in
description: "octorotor, 15x5 in two-blade props, 5 kg, ground microphone, open air"
mass_kg: 5.0
sample_rate: 16000
rotors:
  count: 8
  layout: x
  arm_length_m: 0.55
  height_m: 0.03
propeller:
  diameter_in: 15.0
  pitch_in: 5.0
  blades: 2
  thrust_coefficient: 0.11
  harmonic_decay: 10.0
motor:
  poles: 28
  tone_level_db: -24.0
  pwm_hz: 1000.0
  pwm_level_db: -38.0
thrust:
  low: 0.8
  medium: 1.0
  high: 1.25
damage:
  prop_a_in: 12.9
  prop_b_in: 14.4
  imbalance_db: 0.0
microphone:
  mount: ground
  position_m: [2.0, -1.0, 0.5]
  jitter_m: 0.3
environment:
  kind: free_field
  altitude_m: [1.0, 3.0]
background:
  snr_db: [10.0, 25.0]
  colour: brown
variation:
  rotor_spread_pct: 1.0
  rpm_wander_pct: 0.5
  wind_pct: [0.0, 0.8]
  harmonic_jitter_db: 2.0
  residual_imbalance_db: [-45.0, -32.0]
  broadband_db: [-16.0, -6.0]
  level_dbfs: [-30.0, -16.0]
