# The built-in experiment of `diag run`: the whole pipeline, small enough for a few minutes on
# two CPU cores. Same shape as paper.yaml, with fewer and shorter clips, one seed.
name: quickstart
description: >
  A small run of the whole pipeline: generate quad_a, quad_b and a three-airframe synthetic
  fleet, train the paper's CNN on quad_a, pretrain propnet on the fleet, fine-tune both on a
  few quad_b clips, and compare them with two baselines. Numbers from so few clips are noisy;
  `diag run paper` is the full-size run.
source: quad_a
target: quad_b
fleet:
  - racer_5in
  - quad_13in
  - hexa_12in
paper_data:
  clips: {healthy: 6, prop_a: 3, prop_b: 3}     # per thrust level: 18 healthy, 18 faulty
  duration_s: 3.0
  seed: 0
fleet_data:
  clips: {healthy: 4, prop_a: 2, prop_b: 2}
  duration_s: 3.0
  seed: 1
protocol:
  train_per_class: 10
  val_per_class: 4
  test_per_class: 4
  shots: [2, 5]
  target_val_per_class: 4
  learning_curve: [0, 2, 5]
  seeds: [0]
training:
  pretrain_epochs: 5
  scratch_epochs: 6
  finetune_epochs: 6
  window_s: 1.0
latency:                 # online detection on quad_b flights (full size: 200 flights of 30 s)
  episodes: 8
  flight_s: 8.0
  shots: 5
  calibrate_by: rate     # 8 flights of 8 s cannot show a rate per hour: take the one they give
