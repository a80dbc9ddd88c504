# @package _global_
# Grid over the rotation-aware hybrid's loss weights (model=camera_polar_hybrid; docs/TRAINING.md).
#   python train.py hparams_search=polar_weights experiment=cpu_camera_hybrid
defaults:
  - override /model: camera_polar_hybrid

optimized_metric: val/horizontal_m_mean
optimized_mode: min

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.tilt_weight: 0.25,0.5,1.0
      model.xy_weight: 0.025,0.05,0.1
