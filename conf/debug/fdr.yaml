# @package _global_
# One train, val and test batch: does the whole path run?
trainer:
  fast_dev_run: true
  accelerator: cpu
  devices: 1
data:
  num_workers: 0
