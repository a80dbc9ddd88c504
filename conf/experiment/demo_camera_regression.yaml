# @package _global_
# A couple of minutes on a 2-core CPU, over the demo dataset (make demo):
#   python train.py experiment=demo_camera_regression
defaults:
  - override /dataset: demo
  - override /optimizer: adamw
  - override /model: camera_regression
  - override /trainer: cpu

tags: [demo, camera_regression]
data:
  image_size: 96
  batch_size: 24
  rotations: random
  num_workers: 2
model:
  optimizer:
    lr: 2.0e-4
  scheduler:
    step_size: 2
    gamma: 0.7
  channels_last: true

trainer:
  precision: bf16-mixed
  max_epochs: 4
  max_time: "00:00:03:00"
