# @package _global_
# Optuna (TPE) search over the hybrid's learning rate and loss weights.
# The sweeper writes <sweep dir>/optimization_results.yaml; best.yaml names the best job too.
#   python train.py hparams_search=optuna experiment=cpu_paper_camera_hybrid hydra.sweeper.n_trials=20
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe
  - override /model: camera_hybrid

optimized_metric: val/horizontal_m_mean
optimized_mode: min

hydra:
  mode: MULTIRUN
  sweeper:
    storage: null
    study_name: xview_camera_hybrid
    n_jobs: 1
    direction: minimize
    n_trials: 20
    sampler:
      seed: 42
      n_startup_trials: 5
    params:
      model.optimizer.lr: tag(log, interval(1e-5, 1e-3))
      model.alpha: tag(log, interval(3.0, 100.0))
      model.beta: interval(0.25, 4.0)
      model.gamma: interval(0.1, 2.0)
