# @package _global_
# Overfit a couple of batches: labels and frames must be learnable.
trainer:
  overfit_batches: 2
  max_epochs: 100
  accelerator: cpu
  devices: 1
data:
  rotations: none
callbacks:
  early_stopping: null
