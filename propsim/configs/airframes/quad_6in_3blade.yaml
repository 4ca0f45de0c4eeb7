name: quad_6in_3blade
description: "500 g-class 6 in three-blade quad (the class of a Parrot Bebop 2), body microphone, indoors"
mass_kg: 0.5
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.13
  height_m: 0.02
propeller:
  diameter_in: 6.0
  pitch_in: 3.5
  blades: 3
  thrust_coefficient: 0.12
  harmonic_decay: 8.0
motor:
  poles: 12
  tone_level_db: -24.0
  pwm_hz: 2500.0
  pwm_level_db: -38.0
thrust:
  low: 0.8
  medium: 1.0
  high: 1.25
damage:              # the paper's 8.6 in and 9.6 in of a 10 in prop, scaled to 6 in
  prop_a_in: 5.16
  prop_b_in: 5.76
  imbalance_db: 0.0
microphone:
  mount: body
  position_m: [0.0, 0.04, -0.03]
  jitter_m: 0.01
environment:
  kind: room
  altitude_m: [1.0, 1.8]
  room_min_m: [4.0, 3.5, 2.5]
  room_max_m: [9.0, 7.0, 3.5]
  rt60_s: [0.25, 0.7]
  max_order: 12
background:
  snr_db: [10.0, 25.0]
  colour: white
variation:
  rotor_spread_pct: 1.0
  rpm_wander_pct: 0.5
  wind_pct: [0.0, 0.2]
  harmonic_jitter_db: 2.0
  residual_imbalance_db: [-45.0, -32.0]
  broadband_db: [-16.0, -6.0]
  level_dbfs: [-30.0, -16.0]
