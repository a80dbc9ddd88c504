# @package _global_
# The paper's recipe for camera_hybrid (§III-B) on a GPU:
#   python train.py experiment=paper_camera_hybrid model.pretrained=/path/to/alexnet_places365.pth.tar
defaults:
  - override /dataset: paper
  - override /optimizer: sgd
  - override /model: camera_hybrid
  - override /trainer: gpu

tags: [paper, camera_hybrid]
data:
  image_size: 224            # §III: 224-px inputs
  batch_size: 64             # §III-B
  rotations: all4            # §II: ~27K pairs x 4 rotations = ~108K per epoch
  num_workers: 8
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
trainer:
  max_epochs: 30             # the paper does not say; 30 epochs = 7 decays
