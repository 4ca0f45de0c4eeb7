# The enrolment benchmark (`diag run enrol`), on the ICSV31 AI Challenge's and DCASE Task 2's
# terms: each drone enrolled on healthy audio alone and scored by ROC-AUC and pAUC (FPR <= 0.1),
# with false alarms and detections at the threshold enrolment sets without test data. About an
# hour on two CPU cores, and the five commands' fine-tunings beside (baselines below; about 30 s
# a drone at 60 s on one thread, five times that at 300 s), and the ceiling's 25 times each
# amount of healthy audio (synthetic.ceiling_audio_times; 1,500 s a drone at 60 s, 15 s of one
# core to render and embed; at 300 s five times that, about 40 more minutes on two cores for
# 20 drones and 3 seeds); every drone of every seed is saved when done and skipped by a rerun.
name: enrol
kind: enrol
description: >
  Synthetic drones of a family no model was pretrained on (fleet_own: each with its own healthy
  unevenness), enrolled on 10, 60 and 300 s of healthy flights and judged on flights elsewhere,
  every damage kind, raw and through ESC-50 fold 4 at 20, 10, 0 and -5 dB; the real Bebop 2
  and Mambo, each enrolled on some of its recordings and judged on the others. Beside diag
  enroll: its three terms alone, the naive nearest neighbour on log spectra, the five-command
  path of today (diag import, propsim fit, diag inject, diag distract, diag finetune on the
  enrolment audio alone), and the shaft-order levels against the drone's own.
enrol_seconds: [10.0, 60.0, 300.0]
false_alarms: 0.01
synthetic:
  family: fleet_own
  airframes: 20
  seed: 2026
  flight_s: 5.0
  test_s: 2.0
  healthy_tests: 12
  faults_per_kind: 4
real:
  root: ../shared/realdata
  drones:
    - {folder: alemadi/bebop, blades: 3}
    - {folder: alemadi/membo, blades: 2}
  enrol_share: 0.6
test_noise: esc50-test
# optional baselines ([] for none): five_commands, the path of today
# (diag/experiments/enrol/five_commands.py), one fine-tuning of the shipped fleet model per
# drone, amount and seed, every one of its epochs run
baselines: [five_commands]
five_commands_epochs: 3
seeds: [0, 1, 2]
