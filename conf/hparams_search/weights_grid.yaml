# @package _global_
# Grid over the hybrid's loss weights (paper §III-B: "we test different values";
# best alpha = 30, beta = 1.0, gamma = 0.5). <sweep dir>/best.yaml names the best job.
#   python train.py hparams_search=weights_grid experiment=cpu_paper_camera_hybrid
defaults:
  - override /model: camera_hybrid

optimized_metric: val/error3d_m_mean
optimized_mode: min

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.alpha: 10,30,100
      model.beta: 0.5,1.0
      model.gamma: 0.25,0.5,1.0
