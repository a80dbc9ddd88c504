_target_: lightning.pytorch.trainer.Trainer
default_root_dir: ${paths.output_dir}
min_epochs: 1
max_epochs: 30
max_time: null            # "DD:HH:MM:SS" stops fitting after that long
accelerator: cpu
devices: 1
precision: 32-true
check_val_every_n_epoch: 1
log_every_n_steps: 10
deterministic: false
