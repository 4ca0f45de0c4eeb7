# Quadrotor A of the reference paper (Liu, Chen, Zheng): a 450-class frame on 10x4.5 in
# two-blade props, recorded outdoors by a microphone on the body.
name: quad_a
description: "450 mm quadrotor, 10x4.5 in two-blade props, 14-pole motors, body microphone, open air"
mass_kg: 1.4
sample_rate: 16000
rotors:
  count: 4
  layout: x
  arm_length_m: 0.225
  height_m: 0.03
propeller:
  diameter_in: 10.0
  pitch_in: 4.5
  blades: 2
  thrust_coefficient: 0.11     # Multistar 1045 on 780 KV: 482 g at 5,568 rpm
  harmonic_decay: 10.0
motor:
  poles: 14
  tone_level_db: -24.0
  pwm_hz: 2200.0
  pwm_level_db: -38.0
thrust:                        # total thrust as a multiple of the weight
  low: 0.8
  medium: 1.0
  high: 1.25
damage:                        # tip-to-tip length with one blade broken short
  prop_a_in: 8.6
  prop_b_in: 9.6
  imbalance_db: 0.0
microphone:
  mount: body
  position_m: [0.0, 0.06, -0.04]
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
  wind_pct: [0.0, 0.6]
  harmonic_jitter_db: 2.0
  residual_imbalance_db: [-45.0, -32.0]
  broadband_db: [-16.0, -6.0]
  level_dbfs: [-30.0, -16.0]
