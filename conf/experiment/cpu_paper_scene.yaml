# @package _global_
# The paper's scene recipe (§III-A) on the cpu_ recipes' data and budget, for the ablation
# (docs/RESULTS.md): the paper's network, optimiser, learning rate, schedule and rotation
# augmentation from random init on the mixed dataset (128 px: the cpu cities and the real tiles), in 26 minutes.
#   python train.py experiment=cpu_paper_scene
# Only how fast it runs differs from experiment=paper_scene: bf16 autocast with channels_last,
# and decoded images in RAM.
defaults:
  - override /dataset: mixed      # the procedural cities and the real tiles with the appearance gap
  - override /optimizer: sgd
  - override /model: scene
  - override /trainer: cpu

tags: [cpu, paper, scene]
data:
  image_size: 128            # the mixed dataset's size
  batch_size: 64             # §III-A
  rotations: all4            # §II
  num_workers: 0
  cache: true
model:
  optimizer:
    lr: 1.0e-5             # §III-A
  scheduler:
    step_size: 4             # §III-A: x0.7 every 4 epochs
    gamma: 0.7
  margin: 100.0
  channels_last: true
trainer:
  precision: bf16-mixed
  max_epochs: 30
  max_time: "00:00:26:00"    # the cpu_ recipes' budget
