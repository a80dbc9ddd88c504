model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: epoch_{epoch:03d}
  monitor: ${optimized_metric}
  mode: ${optimized_mode}
  save_last: false          # Lightning's save_last copies only the epochs that improve: last.ckpt is last_checkpoint's
  save_top_k: 1
  save_weights_only: true   # the best epoch's weights (evaluate.py, the flights, model.pretrained), without the optimiser's state:
                            #   about half a full checkpoint under SGD with momentum, a third under Adam; last.ckpt keeps it all to resume from
  auto_insert_metric_name: false
last_checkpoint:           # checkpoints/last.ckpt after every epoch: what ckpt_path=last resumes
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  enable_version_counter: false
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: ${optimized_metric}
  mode: ${optimized_mode}
  patience: 100            # effectively off by default; experiments lower it
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
progress_bar:               # on a terminal redrawn every refresh_rate batches; in a log once an epoch (xview/io/progress.py)
  _target_: xview.io.progress.ProgressBar
  refresh_rate: 10
epoch_budget:              # with trainer.max_time: end the fit, and its cosine decay (xview.training.budget.CosineLR), after the last epoch that fits
  _target_: xview.training.budget.EpochBudget
  margin: 1.05             # an epoch is planned as margin x the mean wall time of the epochs so far (validation included)
