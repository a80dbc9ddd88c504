# @package _global_
# A couple of minutes on a 2-core CPU, over the demo dataset (make demo):
#   python train.py experiment=demo_scene [model.pretrained=<a demo_camera_hybrid checkpoint>]
# The rotation-aware scene network (model=scene_polar), as the cpu_ recipe.
defaults:
  - override /dataset: demo
  - override /optimizer: adamw
  - override /model: scene_polar
  - override /trainer: cpu

tags: [demo, scene]
data:
  image_size: 96
  batch_size: 32
  rotations: random
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 5.0e-4
  log_radius: true
  min_radius: 0.0625
trainer:
  precision: bf16-mixed
  max_epochs: 6
  max_time: "00:00:02:00"
