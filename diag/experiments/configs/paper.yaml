# The reference paper's protocol (Liu, Chen, Zheng) on quad_a and quad_b, with our pipeline
# beside it. 160 clips of 6 s per airframe: 80 healthy, 80 damaged (half prop_a, half prop_b),
# all three thrust levels; per class 50 train, 15 validation, 15 test on A; on B, 5 or 10 shots
# per class, 15 validation per class, the rest test. Five seeds.
name: paper
description: >
  The paper's four rows: paper_cnn trained and tested on quadrotor A; that model on all of B
  with no transfer; fine-tuned on 10 and on 20 clips of B. Then the same rows for our pipeline:
  propnet pretrained on seven synthetic airframes (never quad_b) and fine-tuned on A, then on
  the same B clips. A learning curve on B for 0 to 20 shots per class puts both beside
  paper_cnn trained from scratch on the shots and a classical shaft-order baseline.
source: quad_a
target: quad_b
fleet:
  - racer_5in
  - micro_3in
  - quad_7in
  - quad_9in_3blade
  - quad_13in
  - hexa_12in
  - octo_15in
paper_data:
  clips: {healthy: 27, prop_a: 14, prop_b: 14}   # per thrust: 81 healthy, 84 damaged; 80 each used
  duration_s: 6.0
  seed: 0
fleet_data:
  clips: {healthy: 8, prop_a: 4, prop_b: 4}      # per thrust: 48 clips per airframe
  duration_s: 6.0
  seed: 1
protocol:
  train_per_class: 50
  val_per_class: 15
  test_per_class: 15
  shots: [5, 10]
  target_val_per_class: 15
  learning_curve: [0, 2, 5, 10, 20]
  seeds: [0, 1, 2, 3, 4]
training:
  pretrain_epochs: 25
  scratch_epochs: 30
  finetune_epochs: 20
  window_s: 1.0
latency:                 # online detection: 200 quad_b flights of 30 s (calibrated on others: 6 healthy hours)
  episodes: 200
  flight_s: 30.0
  shots: 10
  stream_clips_per_class: 300   # the 10-shot model tuned further on detector windows of quad_b
  every_n_hops: 2
