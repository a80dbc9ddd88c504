# @package _global_
# A couple of minutes on a 2-core CPU, over the demo dataset (make demo):
#   python train.py experiment=demo_camera_hybrid
# The rotation-aware hybrid (model=camera_polar_hybrid), as the cpu_ recipe but with the pose head's tilt
# (model.tilt_head=pose, the default; the cpu_ recipe's model.tilt_head=uav is untested within the demo's budget).
defaults:
  - override /dataset: demo
  - override /optimizer: adamw
  - override /model: camera_polar_hybrid
  - override /trainer: cpu

tags: [demo, camera_hybrid]
data:
  image_size: 96
  batch_size: 32
  rotations: random
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 2.0e-3
  log_radius: true
  min_radius: 0.0625
trainer:
  precision: bf16-mixed
  max_epochs: 12
  max_time: "00:00:03:00"
