# @package _global_
# The paper's recipe for camera_regression (§IV-A) on a GPU:
#   python train.py experiment=paper_camera_regression model.pretrained=/path/to/alexnet_places365.pth.tar
defaults:
  - override /dataset: paper
  - override /optimizer: sgd
  - override /model: camera_regression
  - override /trainer: gpu

tags: [paper, camera_regression]
data:
  image_size: 224            # §III: 224-px inputs
  batch_size: 64             # §IV-A
  rotations: all4            # §II: ~27K pairs x 4 rotations = ~108K per epoch
  num_workers: 8
model:
  optimizer:
    lr: 3.0e-5             # §IV-A
  scheduler:
    step_size: 4             # §IV-A: x0.7 every 4 epochs
    gamma: 0.7
  beta: 1.0
  gamma: 0.5
trainer:
  max_epochs: 30             # the paper does not say; 30 epochs = 7 decays
