# The fleet family's shapes, each member a drone with its own healthy unevenness, the same on
# every flight (airframe `unevenness`): its blades' mismatch at a level drawn once from -36 to
# -6 dB, which puts the loudest healthy shaft order that is not a blade-pass harmonic at about
# -22 to -1 dB against the blade-pass tone (scripts/order_levels.py: the real Mambo -11.0 dB,
# propsim's per-clip draws -21.4 to -16.8 dB), and each rotor's trim. What differs between
# flights is drawn per clip: speed spread and wander, room, place, microphone jitter, noise,
# recorder. No model is pretrained on it: diag run enrol judges detectors on drones it never
# drew. Like fleet, never like the reference quad_a and quad_b nor transfer.yaml's held-out
# airframes.
name: fleet_own
description: "drones of the fleet's shapes, each with its own healthy unevenness (-36 to -6 dB blade mismatch), the same every flight"
airframes: 100
rotor_count: [3, 4, 6, 8]
blades: [2, 3, 4, 5]
diameter_in: [2.0, 30.0]
pitch_ratio: [0.35, 0.8]
thrust_coefficient: [0.08, 0.14]
disc_loading_n_per_m2: [40.0, 100.0]
arm_clearance: [1.05, 1.5]
motor_poles: [12, 14, 22]
harmonic_decay: [6.0, 14.0]
microphone_mount: [body, ground]
environment: [free_field, room]
background_colour: [white, pink, brown]
snr_db: [5.0, 30.0]
own_unevenness_db: [-36.0, -6.0]
own_trim_pct: 1.5
damage_kinds: [chipped_tip, bent_blade, added_mass, cracked_blade]
severity:
  chipped_tip: [0.02, 0.10]
  bent_blade: [0.05, 0.25]
  added_mass: [0.03, 0.15]
  cracked_blade: [0.05, 0.25]
exclude: [quad_a, quad_b, quad_9in_3blade, hexa_12in]
recording: {}
