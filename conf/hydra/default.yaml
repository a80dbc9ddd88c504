# Run folders under outputs/<task>/; multirun jobs share one sweep folder.
run:
  dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
callbacks:
  best_result:
    _target_: xview.training.sweep.BestResult   # multiruns: <sweep dir>/best.yaml names the best job
