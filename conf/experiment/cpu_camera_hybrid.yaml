# @package _global_
# The camera-hybrid role on a 2-core CPU in <= 30 minutes (measured: docs/TRAINING.md, docs/RESULTS.md):
#   python train.py experiment=cpu_camera_hybrid
# xview's rotation-aware network (model=camera_polar_hybrid: polar heading classification,
# pose regression in the heading-aligned frame) from random init; decoded images in RAM;
# half the training crops re-cut up to 25 m off their look point (the flight's database grid).
# The paper's network at the same budget: experiment=cpu_paper_camera_hybrid.
defaults:
  - override /dataset: cpu
  - override /optimizer: adamw
  - override /model: camera_polar_hybrid
  - override /trainer: cpu

tags: [cpu, camera_hybrid]
data:
  image_size: 128
  batch_size: 64
  rotations: random
  num_workers: 0             # images come from RAM (data.cache): workers would only compete for the 2 cores
  cache: true
  sat_jitter_m: 25.0
  sat_jitter_fraction: 0.5
model:
  optimizer:
    lr: 2.0e-3
  log_radius: true
  min_radius: 0.0625
trainer:
  precision: bf16-mixed
  max_epochs: 20             # the cosine schedule's length (~70 s an epoch here)
  max_time: "00:00:26:00"    # a safety stop on a slower machine
