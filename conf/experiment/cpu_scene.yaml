# @package _global_
# The scene role on a 2-core CPU in <= 30 minutes (measured: docs/TRAINING.md, docs/RESULTS.md):
#   python train.py experiment=cpu_scene [model.pretrained=<a cpu_camera_hybrid checkpoint>]
# xview's rotation-aware scene network (model=scene_polar: polar descriptors, the best
# circular correlation as similarity, InfoNCE over the batch with same-city hard negatives).
# model.pretrained starts its trunks from a camera_polar_hybrid checkpoint (pretraining on the
# generated worlds). The paper's network at the same budget: experiment=cpu_paper_scene.
defaults:
  - override /dataset: mixed      # the procedural cities and the real tiles with the appearance gap
  - override /optimizer: adamw
  - override /model: scene_polar
  - override /trainer: cpu

tags: [cpu, scene]
data:
  image_size: 128
  batch_size: 64             # 64 UAV images, their 64 crops and 64 same-city crops >= 100 m away
  rotations: random
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 1.0e-3
  log_radius: true
  min_radius: 0.0625
trainer:
  precision: bf16-mixed
  max_epochs: 14             # the cosine schedule's length (~64 s an epoch on this 2-core CPU: about 15 min)
  max_time: "00:00:26:00"
