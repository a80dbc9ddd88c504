# @package _global_
# The best recipe found for camera_hybrid on a 2-core CPU in <= 45 minutes (measured; README):
#   python train.py experiment=cpu_camera_hybrid
# 128-px inputs, bf16 autocast with channels_last (~1.3x faster here), AdamW from
# random init, one random rotation per pair per epoch, stopped by max_time.
defaults:
  - override /dataset: cpu
  - override /optimizer: adamw
  - override /model: camera_hybrid
  - override /trainer: cpu

tags: [cpu, camera_hybrid]
data:
  image_size: 128
  batch_size: 32
  rotations: random
  num_workers: 2
model:
  optimizer:
    lr: 1.0e-4
  scheduler:
    step_size: 3
    gamma: 0.7
  channels_last: true
  freeze_trunk_epochs: 0     # random init: no pretrained trunk to protect (the paper freezes Places365 trunks)
trainer:
  precision: bf16-mixed
  max_epochs: 40
  max_time: "00:00:14:00"    # 14 min of fitting; with validation and test the run stays well under 45 min
