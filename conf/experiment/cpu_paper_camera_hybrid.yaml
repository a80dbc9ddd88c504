# @package _global_
# The paper's camera_hybrid recipe (§III-B) on the cpu_ recipes' data and budget, for the ablation
# (docs/RESULTS.md): the paper's network, optimiser, learning rate, schedule and rotation
# augmentation from random init on the mixed dataset (128 px: the cpu cities and the real tiles), in 26 minutes.
#   python train.py experiment=cpu_paper_camera_hybrid
# Only how fast it runs differs from experiment=paper_camera_hybrid: bf16 autocast with channels_last,
# and decoded images in RAM.
defaults:
  - override /dataset: mixed_tiles_gap   # the cpu_ hybrid's data: the procedural cities, and the real tiles with the appearance gap
  - override /optimizer: sgd
  - override /model: camera_hybrid
  - override /trainer: cpu

tags: [cpu, paper, camera_hybrid]
data:
  image_size: 128            # the mixed dataset's size
  batch_size: 64             # §III-B
  rotations: all4            # §II
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 3.0e-5             # §III-B
  scheduler:
    step_size: 4             # §III-B: x0.7 every 4 epochs
    gamma: 0.7
  alpha: 30.0
  beta: 1.0
  gamma: 0.5
  num_cells: 64
  xy_estimate: argmax
  freeze_trunk_epochs: 2
  channels_last: true
trainer:
  precision: bf16-mixed
  max_epochs: 30
  max_time: "00:00:26:00"    # the cpu_ recipes' budget
