# @package _global_
# The cell count of the hybrid (paper: 64 cells of 50 m); 256 cells of 25 m can beat the
# paper's ~25 m arg-max error floor. <sweep dir>/best.yaml names the best job.
#   python train.py hparams_search=num_cells experiment=cpu_paper_camera_hybrid
defaults:
  - override /model: camera_hybrid

optimized_metric: val/horizontal_m_mean
optimized_mode: min

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.num_cells: 16,64,256
