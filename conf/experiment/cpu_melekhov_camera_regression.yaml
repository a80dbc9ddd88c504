# @package _global_
# The Melekhov-faithful regression network (model=camera_regression) with the cpu training recipe
# (the regression role itself is experiment=cpu_camera_regression, the rotation-aware network):
#   python train.py experiment=cpu_melekhov_camera_regression
# From random init it stays at the predict-the-centre floor on this budget (docs/TRAINING.md).
# 128-px inputs, bf16 autocast with channels_last (~1.3x faster here), AdamW from random
# init, one random rotation per pair per epoch, decoded images in RAM, stopped by max_time.
# The paper's optimiser and schedule at the same budget: experiment=cpu_paper_camera_regression.
defaults:
  - override /dataset: cpu
  - override /optimizer: adamw
  - override /model: camera_regression
  - override /trainer: cpu

tags: [cpu, camera_regression, melekhov]
data:
  image_size: 128
  batch_size: 32
  rotations: random
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 1.0e-4
  scheduler:
    step_size: 3
    gamma: 0.7
  channels_last: true

trainer:
  precision: bf16-mixed
  max_epochs: 40
  max_time: "00:00:26:00"
