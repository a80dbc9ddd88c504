model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: epoch_{epoch:03d}
  monitor: ${optimized_metric}
  mode: ${optimized_mode}
  save_last: true
  save_top_k: 1
  auto_insert_metric_name: false
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: ${optimized_metric}
  mode: ${optimized_mode}
  patience: 100            # effectively off by default; experiments lower it
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
