# Lightning's own DDP across GPUs and nodes (docs/TRAINING.md: how to launch).
defaults:
  - default
accelerator: gpu
strategy: ddp
devices: 4
num_nodes: 1
sync_batchnorm: false
precision: 16-mixed
use_distributed_sampler: true
