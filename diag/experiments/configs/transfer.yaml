# kind: transfer. Pretrain on the randomised fleet (propsim/configs/families/fleet.yaml, which
# never draws anything like the held-out airframes) with real noise mixed into every clip, then
# test on each held-out airframe flown outdoors at low SNR with real noise never heard in
# training (ESC-50 fold 4), the milder kinds of damage included. Sized for two shared CPU
# cores; the full-size run is 100 airframes of 2 s clips (fleet.airframes, duration_s).
name: transfer
kind: transfer
description: >
  Transfer beyond propsim's reference airframes: propnet and paper_cnn pretrained on a
  randomised fleet mixed with real noise (ESC-50 folds 1-3 and a 24 h soundscape), fine-tuned
  on K clips per class of a held-out airframe, tested on other clips of it outdoors at -5 to
  5 dB SNR with ESC-50 fold 4, beside the classical shaft-order baseline.
fleet:
  family: fleet
  airframes: 24
  clips_per_cell: 4          # healthy per thrust level; faults 1 per kind per thrust level
  duration_s: 1.0
  seed: 7
  noise: real
  noise_snr_db: [-5.0, 20.0]
targets:
  - airframes/quad_9in_3blade_outdoor.yaml
  - airframes/hexa_12in_outdoor.yaml
  - airframes/coax_y6_12in_outdoor.yaml
target_data:
  pool: {healthy: 9, prop_a: 1, prop_b: 1, chipped_tip: 2, bent_blade: 2, added_mass: 2,
         cracked_blade: 2}   # per thrust level; over the 3: 27 healthy, 30 faulty
  test: {healthy: 4, prop_a: 1, prop_b: 1, chipped_tip: 1, bent_blade: 1, added_mass: 1,
         cracked_blade: 1}   # per thrust level; over the 3: 12 healthy, 18 faulty
  duration_s: 1.0
  pool_seed: 101
  test_seed: 202
  pool_noise: real
  test_noise: esc50-test
  pool_snr_db: [-5.0, 20.0]
  test_snr_db: [-5.0, 5.0]
protocol:
  learning_curve: [0, 2, 5, 10, 20]
  val_per_class: 4
  seeds: [0, 1, 2]
  snr_bands: 3               # the test set also scored per third of test_snr_db (report.md)
  # leave_one_out: true also tests each airframe from networks pretrained on the fleet plus
  # the other airframes' pools (never its own): about 2.6 times the run time (README)
# networks: [propnet, paper_cnn]   # the default; streamnet may join (docs/transfer.md)
training:
  pretrain_epochs: 6
  finetune_epochs: 6
  window_s: 1.0
  batch_size: 32
