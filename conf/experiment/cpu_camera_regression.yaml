# @package _global_
# The camera-regression role on a 2-core CPU in <= 30 minutes (measured: docs/RESULTS.md):
#   python train.py experiment=cpu_camera_regression
# The rotation-aware network with every output regressed, the heading too
# (model=camera_polar_regression); everything else is cpu_camera_hybrid's recipe, so the
# two differ only in classifying or regressing the heading (the paper's §IV-A comparison).
# The Melekhov-faithful network: experiment=cpu_paper_camera_regression (the paper's optimiser)
# and experiment=cpu_melekhov_camera_regression (this machine's optimiser).
defaults:
  - override /dataset: cpu
  - override /optimizer: adamw
  - override /model: camera_polar_regression
  - override /trainer: cpu

tags: [cpu, camera_regression]
data:
  image_size: 128
  batch_size: 64
  rotations: random
  num_workers: 0             # images come from RAM (data.cache): workers would only compete for the 2 cores
  cache: true
  sat_jitter_m: 30.0
  sat_jitter_fraction: 0.75
model:
  optimizer:
    lr: 2.0e-3
  log_radius: true
  min_radius: 0.0625
  tilt_weight: 1.0
trainer:
  precision: bf16-mixed
  max_epochs: 24             # the cosine schedule's length (~69 s an epoch here)
  max_time: "00:00:29:00"    # a safety stop on a slower machine
