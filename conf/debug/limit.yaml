# @package _global_
# A few batches per epoch, a few epochs.
trainer:
  limit_train_batches: 5
  limit_val_batches: 2
  limit_test_batches: 2
  max_epochs: 3
  accelerator: cpu
  devices: 1
