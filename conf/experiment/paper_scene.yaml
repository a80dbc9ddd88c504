# @package _global_
# The paper's recipe for scene (§III-A) on a GPU:
#   python train.py experiment=paper_scene model.pretrained=/path/to/alexnet_places365.pth.tar
defaults:
  - override /dataset: paper
  - override /optimizer: sgd
  - override /model: scene
  - override /trainer: gpu

tags: [paper, scene]
data:
  image_size: 224            # §III: 224-px inputs
  batch_size: 64             # §III-A: 64 UAV images -> 64 matching + 64 non-matching pairs
  rotations: all4            # §II: ~27K pairs x 4 rotations = ~108K per epoch
  num_workers: 8
model:
  optimizer:
    lr: 1.0e-5             # §III-A
  scheduler:
    step_size: 4             # §III-A: x0.7 every 4 epochs
    gamma: 0.7
  margin: 100.0
trainer:
  max_epochs: 30             # the paper does not say; 30 epochs = 7 decays
